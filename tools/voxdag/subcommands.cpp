// The voxdag subcommands' options (see subcommands.hpp): one add_* function per subcommand.
#include "subcommands.hpp"

namespace voxdag::cli {
namespace {

// A required ".vdag file" positional that must exist.
CLI::Option* add_vdag_file(CLI::App* app, std::string& file) {
  return app->add_option("file", file, ".vdag file")->required()->check(CLI::ExistingFile);
}

Subcommand add_build(CLI::App& app, BuildOptions& o) {
  auto* b = app.add_subcommand("build", "Build a .vdag from a voxel, point or mesh file");
  b->add_option("input", o.inputs,
                "Inputs: .vox .ply .binvox, or meshes (.gltf .glb .obj .fbx .dae ...); several "
                "inputs need -o to name a folder")
      ->required()
      ->check(CLI::ExistingFile);
  b->add_option("-o,--output", o.output,
                "Output .vdag file, or a folder (existing, ending in '/', or with several "
                "inputs) that receives <input stem>.vdag per input")
      ->required();
  b->add_option("--up", o.up,
                "Up axis recorded in the file for the renderer's views (default: y for glTF and "
                "OBJ, else z); the voxels are not rotated")
      ->check(CLI::IsMember({"x", "y", "z"}));
  b->add_option("-r,--resolution", o.settings.resolution,
                "Grid cells per axis, a power of two (default: the input's own size; meshes 1024)");
  b->add_flag("--mips", o.settings.mips, "Store colors at all levels (3D mipmaps)");
  b->add_option("--index", o.index, "Color index layout: counts (smaller) or prefix (faster)")
      ->check(CLI::IsMember({"counts", "prefix"}));
  b->add_option("--dag", o.dag,
                "DAG variant to store: svdag (plain 32-bit words, default), ssvdag (subtrees "
                "merged up to mirroring, bit-packed; docs/algorithms.md), psvdag (bit-packed only)")
      ->check(CLI::IsMember({"svdag", "ssvdag", "psvdag"}));
  o.settings.codec = kDefaultCodec;
  auto* codec = b->add_option(
      "--codec", o.settings.codec,
      "Color codec (default auto:lossless: the smallest lossless randomly accessible one, "
      "measured; with --part or --mpi block:lossless): raw (24 bits), bc1 (4 bits), "
      "vbr[:threshold=0.05|:psnr=DB] (variable), palette (lossless, <= 65536 colors), "
      "block[:psnr=DB|:lossless], image[:png|webp|avif|jxl|jpeg][:q=Q] (2D Morton image), "
      "auto:lossless or auto:psnr=DB (the smallest randomly accessible codec meeting it, "
      "measured); see docs/codecs.md");
  codec->default_str(kDefaultCodec);
  b->add_flag("--lossy", o.lossy,
              "Lossy colors at 38.5 dB RGB-PSNR: the same as --codec auto:psnr=38.5 (with --part "
              "or --mpi: block:psnr=38.5)")
      ->excludes(codec);
  b->add_option("-j,--threads", o.settings.threads, "Worker threads (default: all cores)");
  b->add_option("--chunk", o.settings.chunk_size,
                "Meshes: sub-volume edge in cells, a power of two in [4, 128] (default 64); the "
                "result does not depend on it");
  b->add_option("--memory", o.settings.memory_budget,
                "Memory budget (e.g. 2G, 512M); past it the color stream and the encoded "
                "colors go to temporary files, same output (default: no budget)")
      ->transform(CLI::AsSizeValue(false));
  b->add_option("--spill-dir", o.settings.spill_dir,
                "Folder for --memory's temporary files (default: the output's folder)");
  b->add_option("--blend-cutoff", o.settings.blend_cutoff,
                "Meshes: a BLEND (semi-transparent) surface is voxelized where its alpha is at "
                "least this (0-1; 0 keeps all, as opaque). MASK materials use their alphaCutoff")
      ->check(CLI::Range(0.0f, 1.0f))
      ->default_str("0.5");
  b->add_flag("--json", o.json, "Print the result's info as JSON");
  b->add_option("--part", o.part,
                "I/N: build part I (from 0) of N chunk ranges into a .vdagp for voxdag merge "
                "(codecs that stream: raw, vbr, bc1, block; the default codec is then "
                "block:lossless; leaf colors)");
  b->add_flag("--mpi", o.mpi,
              "Under mpirun: one part per rank, merged by a reduction tree, rank 0 writes -o");
  b->footer(
      "Example: voxdag build ../shared/data/vox/mmmm/obj_house3.vox -o house.vdag --index prefix");
  return {b, {}, {}, [&o, codec](const GlobalOptions& g) {
            o.codec_given = codec->count() > 0;
            return run_build(g, o);
          }};
}

Subcommand add_merge(CLI::App& app, MergeOptions& o) {
  auto* mg = app.add_subcommand("merge", "Merge the parts of a build --part I/N into one .vdag");
  mg->add_option("parts", o.parts, "The N part files (.vdagp), any order")
      ->required()
      ->check(CLI::ExistingFile);
  mg->add_option("-o,--output", o.output, "Output .vdag file")->required();
  mg->add_option("--memory", o.memory_budget, "Memory budget for the color encoding (e.g. 2G)")
      ->transform(CLI::AsSizeValue(false));
  mg->add_option("--spill-dir", o.spill_dir,
                 "Folder for the merged stream's temporary files (default: the output's folder)");
  mg->add_option("-j,--threads", o.threads, "Worker threads (default: all cores)");
  mg->add_flag("--json", o.json, "Print the result's info as JSON");
  mg->footer("Example: voxdag merge part-*.vdagp -o scene.vdag");
  return {mg, {}, {}, [&o](const GlobalOptions& g) { return run_merge(g, o); }};
}

Subcommand add_info(CLI::App& app, InfoOptions& o) {
  auto* i = app.add_subcommand("info", "Sizes, counts and settings of a .vdag");
  add_vdag_file(i, o.file);
  i->add_flag("--json", o.json, "Print JSON instead of a table");
  i->add_flag("--verify", o.verify,
              "Also check the color payload's checksum (reads the whole payload)");
  return {i, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_info(g, o); }};
}

Subcommand add_query(CLI::App& app, QueryOptions& o) {
  auto* q = app.add_subcommand("query", "The color of one voxel (or one node with --level)");
  add_vdag_file(q, o.file);
  q->add_option("x", o.x, "x");
  q->add_option("y", o.y, "y");
  q->add_option("z", o.z, "z (coordinates of a cell at --level, default the voxel level)");
  q->add_option("--points", o.points,
                "Query every 'x y z' line of this file ('-': stdin) instead; one output line "
                "each, in the same format");
  q->add_option("--level", o.level,
                "Tree level: 0 = root ... levels = voxels (inner levels need --mips files)");
  q->add_flag("--json", o.json, "Print JSON");
  q->add_flag("--verify", o.verify,
              "Also check the color payload's checksum (reads the whole payload)");
  auto check = [q, &o] {
    if (o.points.empty() && q->count("z") == 0) {
      return usage_error("query needs x y z, or --points FILE");
    }
    if (!o.points.empty() && q->count("x") != 0) {
      return usage_error("query takes x y z or --points, not both");
    }
    return 0;
  };
  return {q, {&o.file}, check, [&o](const GlobalOptions& g) { return run_query(g, o); }};
}

Subcommand add_export(CLI::App& app, ExportOptions& o) {
  auto* e = app.add_subcommand("export", "Write every colored voxel to .ply or .vox");
  add_vdag_file(e, o.file);
  e->add_option("-o,--output", o.output, "Output .ply or .vox")->required();
  e->add_flag("--ascii", o.ascii, "ASCII PLY instead of binary");
  return {e, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_export(g, o); }};
}

Subcommand add_recode(CLI::App& app, RecodeOptions& o) {
  auto* rc = app.add_subcommand("recode", "Re-encode the colors of a .vdag with another codec");
  add_vdag_file(rc, o.file);
  rc->add_option("-o,--output", o.output, "Output .vdag")->required();
  rc->add_option("--codec", o.codec,
                 "Codec spec: raw, bc1, vbr[:threshold=0.05|:psnr=DB], palette, block:lossless, "
                 "image:avif:q=60, auto:psnr=DB, auto:lossless ... (default: keep the colors as "
                 "they are)");
  rc->add_option("--dag", o.dag,
                 "DAG variant to store: svdag (plain), ssvdag (merged up to mirroring, packed), "
                 "psvdag (packed); default: keep the input's")
      ->check(CLI::IsMember({"svdag", "ssvdag", "psvdag"}));
  rc->add_flag("--json", o.json, "Print sizes and errors as JSON");
  rc->footer("Example: voxdag recode scene.vdag -o scene-vbr.vdag --codec vbr:threshold=0.03");
  return {rc, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_recode(g, o); }};
}

Subcommand add_demo(CLI::App& app, DemoOptions& o) {
  auto* d = app.add_subcommand("demo", "Build the built-in procedural scene, save and inspect it");
  d->add_option("-o,--output", o.output, "Output .vdag")->default_str("demo.vdag");
  d->add_option("-r,--resolution", o.resolution, "Grid cells per axis")->default_str("256");
  d->add_flag("--mips", o.mips, "Store colors at all levels");
  return {d, {}, {}, [&o](const GlobalOptions& g) { return run_demo(g, o); }};
}

Subcommand add_render(CLI::App& app, RenderOptions& o) {
  auto* r = app.add_subcommand("render", "Ray-cast a PNG image of a .vdag on the CPU");
  add_vdag_file(r, o.file);
  r->add_option("-o,--output", o.output, "Output .png")->required();
  r->add_option("--width", o.width, "Image width in pixels")->default_str("1024");
  r->add_option("--height", o.height, "Image height in pixels")->default_str("768");
  r->add_option("--camera", o.camera,
                "Camera ex,ey,ez,tx,ty,tz,ux,uy,uz in voxel units (default: frame the scene)");
  r->add_option("--fov", o.fov, "Vertical field of view in degrees")->default_str("50");
  r->add_option("--view", o.view, "Automatic camera direction")
      ->check(CLI::IsMember({"front", "iso", "top"}))
      ->default_str("iso");
  r->add_option("--up", o.up,
                "Up axis of the automatic views (default: the file's META up_axis, else z)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  r->add_option("--lod", o.lod,
                "Stop at nodes smaller than this many pixels, shaded with their mip color "
                "(needs a --mips file)");
  r->add_flag("--shadows", o.shadows, "Hard shadows: a ray towards the light from every lit hit");
  r->add_option("--ao", o.ao, "Ambient-occlusion rays per hit, 0-256 (cosine-weighted, short)")
      ->default_str("0");
  r->add_option("--ao-range", o.ao_range,
                "Length of the AO rays in voxels (default: 1/32 of the scene's extent, >= 4)");
  r->add_option("--spp", o.spp, "Samples per pixel, 1-256 (stratified antialiasing)")
      ->default_str("1");
  r->add_option("--background", o.background, "Background color r,g,b (0-255)");
  r->add_option("--depth", o.depth, "Also write depth as a 16-bit gray PNG");
  r->add_option("--normals", o.normals, "Also write face normals as an RGB PNG");
  r->add_option("-j,--threads", o.threads, "Worker threads (default: all cores)");
  r->add_flag("--json", o.json, "Print the figures as JSON");
  r->footer(
      "Example: voxdag render demo.vdag -o demo.png --view iso --width 800 --height 600\n"
      "         voxdag render demo.vdag -o demo.png --shadows --ao 16 --spp 4");
  return {r, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_render(g, o); }};
}

Subcommand add_diff(CLI::App& app, DiffOptions& o) {
  auto* df = app.add_subcommand(
      "diff", "Compare two .vdag files: same voxels? color PSNR of the second against the first");
  df->add_option("a", o.a, "Reference .vdag")->required()->check(CLI::ExistingFile);
  df->add_option("b", o.b, ".vdag compared with it")->required()->check(CLI::ExistingFile);
  df->add_flag("--json", o.json, "Print JSON");
  return {df, {&o.a, &o.b}, {}, [&o](const GlobalOptions& g) { return run_diff(g, o); }};
}

Subcommand add_export_image(CLI::App& app, ExportImageOptions& o) {
  auto* ei = app.add_subcommand("export-image",
                                "Write the color stream as its 2D Morton layout image (PNG)");
  add_vdag_file(ei, o.file);
  ei->add_option("-o,--output", o.output, "Output .png")->required();
  ei->add_flag("--json", o.json, "Print the figures as JSON");
  ei->footer("Example: voxdag export-image scene.vdag -o colors.png (see docs/codecs.md, image)");
  return {ei, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_export_image(g, o); }};
}

Subcommand add_view(CLI::App& app, ViewOptions& o) {
  auto* vw = app.add_subcommand("view", "Serve an interactive WebGL2 viewer of a .vdag (browser)");
  add_vdag_file(vw, o.file);
  vw->add_option("--port", o.port, "TCP port (0: any free port)")->default_str("8080");
  vw->add_option("--host", o.host, "Address to listen on (default: loopback only)")
      ->default_str("127.0.0.1");
  vw->footer("Example: voxdag view demo.vdag, then open the printed URL (docs/web.md)");
  return {vw, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_view(g, o); }};
}

Subcommand add_export_web(CLI::App& app, ExportWebOptions& o) {
  auto* ew =
      app.add_subcommand("export-web", "Write the viewer and a .vdag's data as a static site");
  add_vdag_file(ew, o.file);
  ew->add_option("-o,--output", o.output, "Output folder")->required();
  ew->footer("Example: voxdag export-web demo.vdag -o site && python3 -m http.server -d site");
  return {ew, {&o.file}, {}, [&o](const GlobalOptions& g) { return run_export_web(g, o); }};
}

}  // namespace

void add_global_options(CLI::App& app, GlobalOptions& g) {
  app.add_flag("-q,--quiet", g.quiet, "No progress bars or log messages");
  app.add_flag("-v,--verbose", g.verbose, "Log each stage");
  app.add_option("--max-memory", g.max_memory,
                 "Refuse, before loading, an input whose estimated needs (a .vdag: its DAG, the "
                 "checks' scratch and the codec's needs, not the payload it reads in place; "
                 "voxel files: their voxel count; meshes: the voxels and color stream) exceed this "
                 "(e.g. 512M, 4G). A check, not a cap on the process (see build --memory)")
      ->transform(CLI::AsSizeValue(false));
}

std::vector<Subcommand> add_subcommands(CLI::App& app, CommandOptions& o) {
  return {add_build(app, o.build),    add_merge(app, o.merge),
          add_info(app, o.info),      add_query(app, o.query),
          add_export(app, o.export_), add_recode(app, o.recode),
          add_demo(app, o.demo),      add_render(app, o.render),
          add_diff(app, o.diff),      add_export_image(app, o.export_image),
          add_view(app, o.view),      add_export_web(app, o.export_web)};
}

}  // namespace voxdag::cli
