// EXT_meshopt_compression and KHR_mesh_quantization (src/import/gltf_meshopt.cpp): each
// compressed or quantized file is made here, as a twin of a plain one, with the meshoptimizer
// encoder (test_converter below), and must voxelize exactly as the plain one does.
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <set>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <meshoptimizer.h>
#include <rapidcheck/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.hpp"
#include "voxdag/format.hpp"
#include "voxdag/io.hpp"
#include "voxdag/voxelize.hpp"
#include "import/gltf_meshopt.hpp"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Bytes = std::vector<std::uint8_t>;
using voxdag::ErrorCode;

Bytes read_bytes(const fs::path& p) {
  auto r = voxdag::read_file_bytes(p);
  EXPECT_TRUE(r) << r.error().to_string();
  return r ? *r : Bytes{};
}
void write_bytes(const fs::path& p, std::span<const std::uint8_t> b) {
  auto r = voxdag::write_file_atomic(p, b);
  ASSERT_TRUE(r) << r.error().to_string();
}
void write_text(const fs::path& p, const std::string& s) {
  write_bytes(p, {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()});
}
std::uint32_t u32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}
void put_u32(Bytes& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

// A glTF asset with one binary buffer (buffer 0) while it is being built or converted.
struct Asset {
  json j;
  Bytes bin;

  std::size_t add_view(const void* data, std::size_t bytes, std::size_t stride = 0) {
    bin.resize((bin.size() + 3) / 4 * 4);
    const std::size_t at = bin.size();
    bin.insert(bin.end(), static_cast<const std::uint8_t*>(data),
               static_cast<const std::uint8_t*>(data) + bytes);
    json v = {{"buffer", 0}, {"byteOffset", at}, {"byteLength", bytes}};
    if (stride) v["byteStride"] = stride;
    j["bufferViews"].push_back(v);
    return j["bufferViews"].size() - 1;
  }
  std::size_t add_accessor(std::size_t view, int ctype, std::size_t count, const char* type,
                           bool normalized = false) {
    json a = {{"bufferView", view}, {"componentType", ctype}, {"count", count}, {"type", type}};
    if (normalized) a["normalized"] = true;
    j["accessors"].push_back(a);
    return j["accessors"].size() - 1;
  }
};

Bytes glb_bytes(const json& j, const Bytes& bin) {
  std::string text = j.dump();
  text.resize((text.size() + 3) / 4 * 4, ' ');
  const std::size_t b = (bin.size() + 3) / 4 * 4;
  Bytes g;
  put_u32(g, 0x46546C67);
  put_u32(g, 2);
  put_u32(g, static_cast<std::uint32_t>(28 + text.size() + b));
  put_u32(g, static_cast<std::uint32_t>(text.size()));
  put_u32(g, 0x4E4F534A);
  g.insert(g.end(), text.begin(), text.end());
  put_u32(g, static_cast<std::uint32_t>(b));
  put_u32(g, 0x004E4942);
  g.insert(g.end(), bin.begin(), bin.end());
  g.resize(28 + text.size() + b, 0);
  return g;
}

// Writes `a` as .glb (buffer 0 the binary chunk) or .gltf (buffer 0 a .bin beside it).
void save(Asset a, const fs::path& path) {
  if (path.extension() == ".glb") {
    a.j["buffers"][0].erase("uri");
    a.j["buffers"][0]["byteLength"] = a.bin.size();
    write_bytes(path, glb_bytes(a.j, a.bin));
  } else {
    const std::string bin = path.stem().string() + ".bin";
    a.j["buffers"][0]["uri"] = bin;
    a.j["buffers"][0]["byteLength"] = a.bin.size();
    write_bytes(path.parent_path() / bin, a.bin);
    write_text(path, a.j.dump(1));
  }
}

// Reads a .glb or a .gltf with external buffers into one Asset: every buffer appended to buffer
// 0, external image URIs made absolute.
Asset load(const fs::path& path) {
  const Bytes file = read_bytes(path);
  Asset a;
  std::vector<Bytes> buffers;
  if (file.size() >= 20 && u32(file.data()) == 0x46546C67) {
    const std::uint32_t jl = u32(file.data() + 12);
    a.j = json::parse(file.begin() + 20, file.begin() + 20 + jl);
    const std::size_t b = 20 + jl;
    if (b + 8 <= file.size())
      buffers.emplace_back(file.begin() + b + 8, file.begin() + b + 8 + u32(file.data() + b));
  } else {
    a.j = json::parse(file.begin(), file.end());
  }
  for (std::size_t i = buffers.size(); i < a.j["buffers"].size(); ++i) {
    buffers.push_back(
        read_bytes(path.parent_path() /
                   voxdag::detail::uri_decode(a.j["buffers"][i]["uri"].get<std::string>())));
  }
  std::vector<std::size_t> base;
  for (const Bytes& b : buffers) {
    a.bin.resize((a.bin.size() + 15) / 16 * 16);
    base.push_back(a.bin.size());
    a.bin.insert(a.bin.end(), b.begin(), b.end());
  }
  for (json& v : a.j["bufferViews"]) {
    v["byteOffset"] = v.value("byteOffset", std::size_t{0}) + base[v["buffer"].get<std::size_t>()];
    v["buffer"] = 0;
  }
  a.j["buffers"] = json::array({json::object()});
  if (a.j.contains("images")) {
    for (json& im : a.j["images"]) {
      if (im.contains("uri") && im["uri"].get<std::string>().rfind("data:", 0) != 0) {
        im["uri"] = fs::absolute(path.parent_path() /
                                 voxdag::detail::uri_decode(im["uri"].get<std::string>()))
                        .string();
      }
    }
  }
  return a;
}

struct ConvertOptions {
  bool triangles = true;     // index views as TRIANGLES (else INDICES)
  bool exponential = false;  // float POSITION views with the EXPONENTIAL filter (24 bits)
  bool octahedral = true;    // byte-normalized VEC4 NORMAL views with the OCTAHEDRAL filter
};

// The test's own gltfpack-like converter: every bufferView that holds only index data, or only
// vertex attributes with one stride divisible by 4, is compressed into the new buffer 0; the
// uncompressed data stays in buffer 1, a fallback placeholder with no URI (or, when
// keep_fallback_data, a .bin file named by the caller through the returned asset).
Asset test_converter(const Asset& in, const ConvertOptions& o = {}) {
  Asset out;
  out.j = in.j;
  const json& acc = in.j["accessors"];
  struct Use {
    bool index = false, attribute = false, other = false;
    std::set<std::size_t> strides;
    std::string attribute_name;
    int ctype = 0;
    bool normalized = false;
  };
  std::vector<Use> use(in.j["bufferViews"].size());
  std::set<std::size_t> index_accessors;
  std::map<std::size_t, std::string> attribute_accessors;
  for (const json& m : in.j["meshes"]) {
    for (const json& p : m["primitives"]) {
      if (p.contains("indices")) index_accessors.insert(p["indices"].get<std::size_t>());
      for (const auto& [name, a] : p["attributes"].items())
        attribute_accessors[a.get<std::size_t>()] = name;
    }
  }
  auto comp = [](int t) { return t == 5126 || t == 5125 ? 4 : t == 5122 || t == 5123 ? 2 : 1; };
  const std::map<std::string, int> ncomp = {{"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4}};
  for (std::size_t i = 0; i < acc.size(); ++i) {
    if (!acc[i].contains("bufferView") || acc[i].contains("sparse")) continue;
    Use& u = use[acc[i]["bufferView"].get<std::size_t>()];
    const json& view = in.j["bufferViews"][acc[i]["bufferView"].get<std::size_t>()];
    const int ct = acc[i]["componentType"];
    const std::size_t elem = comp(ct) * ncomp.at(acc[i]["type"]);
    if (index_accessors.count(i)) {
      u.index = true;
      u.strides.insert(comp(ct));
    } else if (attribute_accessors.count(i)) {
      u.attribute = true;
      u.strides.insert(view.value("byteStride", elem));
      u.attribute_name = attribute_accessors[i];
      u.ctype = ct;
      u.normalized = acc[i].value("normalized", false);
    } else {
      u.other = true;
    }
  }
  out.j["buffers"] =
      json::array({json::object(),
                   {{"byteLength", in.bin.size()},
                    {"extensions", {{"EXT_meshopt_compression", {{"fallback", true}}}}}}});
  for (std::size_t v = 0; v < use.size(); ++v) {
    json& view = out.j["bufferViews"][v];
    const std::size_t off = view.value("byteOffset", std::size_t{0}), len = view["byteLength"];
    const std::uint8_t* data = in.bin.data() + off;
    const Use& u = use[v];
    const std::size_t stride = u.strides.size() == 1 ? *u.strides.begin() : 0;
    const bool ok = !u.other && u.index != u.attribute && stride > 0 && len % stride == 0 &&
                    (u.attribute ? stride % 4 == 0 && stride <= 256 : stride != 1);
    if (!ok) {  // plain view in the new buffer
      out.bin.resize((out.bin.size() + 3) / 4 * 4);
      view["buffer"] = 0;
      view["byteOffset"] = out.bin.size();
      out.bin.insert(out.bin.end(), data, data + len);
      continue;
    }
    const std::size_t count = len / stride;
    std::string mode = "ATTRIBUTES", filter = "NONE";
    Bytes enc, src(data, data + len);
    if (u.index) {
      mode = o.triangles && count % 3 == 0 ? "TRIANGLES" : "INDICES";
      std::vector<std::uint32_t> idx(count);
      for (std::size_t i = 0; i < count; ++i)
        idx[i] = stride == 2 ? data[2 * i] | data[2 * i + 1] << 8 : u32(data + 4 * i);
      const std::size_t vertices = *std::max_element(idx.begin(), idx.end()) + 1;
      if (mode == "TRIANGLES") {
        enc.resize(meshopt_encodeIndexBufferBound(count, vertices));
        enc.resize(meshopt_encodeIndexBuffer(enc.data(), enc.size(), idx.data(), count));
      } else {
        enc.resize(meshopt_encodeIndexSequenceBound(count, vertices));
        enc.resize(meshopt_encodeIndexSequence(enc.data(), enc.size(), idx.data(), count));
      }
    } else {
      if (o.exponential && u.attribute_name == "POSITION" && u.ctype == 5126 && stride == 12) {
        filter = "EXPONENTIAL";
        std::vector<float> f(count * 3);
        std::memcpy(f.data(), data, len);
        meshopt_encodeFilterExp(src.data(), count, stride, 24, f.data());
      } else if (o.octahedral && u.attribute_name == "NORMAL" && u.ctype == 5120 && u.normalized &&
                 stride == 4) {
        filter = "OCTAHEDRAL";
        std::vector<float> f(count * 4);
        for (std::size_t i = 0; i < count * 4; ++i)
          f[i] = static_cast<std::int8_t>(data[i]) / 127.0f;
        meshopt_encodeFilterOct(src.data(), count, stride, 8, f.data());
      }
      enc.resize(meshopt_encodeVertexBufferBound(count, stride));
      enc.resize(meshopt_encodeVertexBuffer(enc.data(), enc.size(), src.data(), count, stride));
    }
    EXPECT_GT(enc.size(), 0u);
    out.bin.resize((out.bin.size() + 3) / 4 * 4);
    json ext = {{"buffer", 0},
                {"byteOffset", out.bin.size()},
                {"byteLength", enc.size()},
                {"byteStride", stride},
                {"count", count},
                {"mode", mode}};
    if (filter != "NONE") ext["filter"] = filter;
    out.bin.insert(out.bin.end(), enc.begin(), enc.end());
    view["buffer"] = 1;
    view["extensions"]["EXT_meshopt_compression"] = ext;
  }
  for (const char* key : {"extensionsUsed", "extensionsRequired"})
    out.j[key].push_back("EXT_meshopt_compression");
  return out;
}

// A textured, vertex-colored height field on integer coordinates (exact in float, in uint16
// and through the exponential filter with 24 bits). quantized: positions as uint16 (stride 8),
// uvs as normalized uint16, colors as normalized uint8, normals as normalized int8 VEC4 and
// 16-bit indices, under KHR_mesh_quantization; else all float with 32-bit indices. The plain
// and quantized assets hold the same values. embed_image: the texture in a bufferView.
Asset height_field(bool quantized, bool embed_image) {
  constexpr int G = 12;
  Asset a;
  a.j = {{"asset", {{"version", "2.0"}}},
         {"scene", 0},
         {"scenes", {{{"nodes", {0}}}}},
         {"nodes", {{{"mesh", 0}}}},
         {"buffers", json::array({json::object()})},
         {"bufferViews", json::array()},
         {"accessors", json::array()}};
  std::vector<std::uint16_t> qpos, quv;
  std::vector<std::uint8_t> qcol;
  std::vector<std::int8_t> qnrm;
  std::vector<float> pos, uv, col, nrm;
  for (int j = 0; j <= G; ++j) {
    for (int i = 0; i <= G; ++i) {
      const std::uint16_t p[3] = {static_cast<std::uint16_t>(i * 80),
                                  static_cast<std::uint16_t>((i * j * 37) % 200 + 3 * i),
                                  static_cast<std::uint16_t>(j * 80)};
      const std::uint16_t t[2] = {static_cast<std::uint16_t>(i * 65535 / G),
                                  static_cast<std::uint16_t>(j * 5461)};
      const std::uint8_t c[4] = {static_cast<std::uint8_t>(40 + i * 17),
                                 static_cast<std::uint8_t>(250 - j * 19),
                                 static_cast<std::uint8_t>((i * j * 7) % 256), 255};
      const std::int8_t n[4] = {static_cast<std::int8_t>(i - 6), 120,
                                static_cast<std::int8_t>(j - 6), 0};
      for (int k = 0; k < 3; ++k) qpos.push_back(p[k]), pos.push_back(p[k]);
      qpos.push_back(0);
      for (int k = 0; k < 2; ++k) quv.push_back(t[k]), uv.push_back(t[k] / 65535.0f);
      for (int k = 0; k < 4; ++k) qcol.push_back(c[k]), col.push_back(c[k] / 255.0f);
      for (int k = 0; k < 4; ++k) qnrm.push_back(n[k]);
      for (int k = 0; k < 3; ++k) nrm.push_back(std::max(n[k] / 127.0f, -1.0f));
    }
  }
  std::vector<std::uint32_t> idx;
  for (int j = 0; j < G; ++j) {
    for (int i = 0; i < G; ++i) {
      const std::uint32_t v = j * (G + 1) + i;
      for (std::uint32_t k : {v, v + G + 1, v + 1, v + 1, v + G + 1, v + G + 2}) idx.push_back(k);
    }
  }
  const std::size_t nv = (G + 1) * (G + 1);
  json attrs;
  std::size_t ia;
  if (quantized) {
    attrs["POSITION"] =
        a.add_accessor(a.add_view(qpos.data(), qpos.size() * 2, 8), 5123, nv, "VEC3");
    attrs["TEXCOORD_0"] =
        a.add_accessor(a.add_view(quv.data(), quv.size() * 2, 4), 5123, nv, "VEC2", true);
    attrs["COLOR_0"] =
        a.add_accessor(a.add_view(qcol.data(), qcol.size(), 4), 5121, nv, "VEC4", true);
    attrs["NORMAL"] =
        a.add_accessor(a.add_view(qnrm.data(), qnrm.size(), 4), 5120, nv, "VEC3", true);
    std::vector<std::uint16_t> i16(idx.begin(), idx.end());
    ia = a.add_accessor(a.add_view(i16.data(), i16.size() * 2), 5123, idx.size(), "SCALAR");
    a.j["extensionsUsed"] = {"KHR_mesh_quantization"};
    a.j["extensionsRequired"] = {"KHR_mesh_quantization"};
  } else {
    attrs["POSITION"] =
        a.add_accessor(a.add_view(pos.data(), pos.size() * 4, 12), 5126, nv, "VEC3");
    attrs["TEXCOORD_0"] = a.add_accessor(a.add_view(uv.data(), uv.size() * 4, 8), 5126, nv, "VEC2");
    attrs["COLOR_0"] = a.add_accessor(a.add_view(col.data(), col.size() * 4, 16), 5126, nv, "VEC4");
    attrs["NORMAL"] = a.add_accessor(a.add_view(nrm.data(), nrm.size() * 4, 12), 5126, nv, "VEC3");
    ia = a.add_accessor(a.add_view(idx.data(), idx.size() * 4), 5125, idx.size(), "SCALAR");
  }
  const std::size_t posa = attrs["POSITION"];
  a.j["accessors"][posa]["min"] = {0, 0, 0};
  a.j["accessors"][posa]["max"] = {960, 236, 960};
  a.j["meshes"] = {
      {{"primitives", {{{"attributes", attrs}, {"indices", ia}, {"material", 0}, {"mode", 4}}}}}};
  a.j["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
  a.j["textures"] = {{{"source", 0}}};
  const fs::path png = voxdag::test::test_data() / "voxelize" / "checker.png";
  if (embed_image) {
    const Bytes img = read_bytes(png);
    a.j["images"] = {
        {{"bufferView", a.add_view(img.data(), img.size())}, {"mimeType", "image/png"}}};
  } else {
    a.j["images"] = {{{"uri", png.string()}}};
  }
  return a;
}

voxdag::VoxelizeSettings res(std::uint32_t n) {
  voxdag::VoxelizeSettings s;
  s.resolution = n;
  return s;
}

voxdag::VoxelSet voxelize(const fs::path& p, std::uint32_t n = 64) {
  auto r = voxdag::voxelize_file(p, res(n));
  EXPECT_TRUE(r) << p << ": " << r.error().to_string();
  return r ? std::move(*r) : voxdag::VoxelSet{};
}

void expect_same(const voxdag::VoxelSet& a, const voxdag::VoxelSet& b, bool colors,
                 const std::string& what) {
  ASSERT_GT(a.size(), 1000u) << what;
  EXPECT_EQ(a.codes, b.codes) << what;
  if (colors) EXPECT_TRUE(a.colors == b.colors) << what;
}

}  // namespace

// ------------------------------------------------------------------------------ equivalence

TEST(Meshopt, CompressedTwinsVoxelizeLikeThePlainFile) {
  voxdag::test::TempDir dir;
  save(height_field(false, false), dir / "plain.gltf");
  const voxdag::VoxelSet want = voxelize(dir / "plain.gltf");
  EXPECT_GT(want.size(), 1000u);
  struct Case {
    const char* name;
    ConvertOptions o;
    bool embed;
    bool colors;
  } cases[] = {
      {"mo_triangles.gltf", {}, false, true},
      {"mo_triangles.glb", {}, true, true},
      {"mo_indices.glb", {.triangles = false}, false, true},
      {"mo_exp.gltf", {.exponential = true}, false, true},
  };
  for (const Case& c : cases) {
    save(test_converter(height_field(false, c.embed), c.o), dir / c.name);
    expect_same(want, voxelize(dir / c.name), c.colors, c.name);
  }
  // A rewrite is plain: rewriting it again finds nothing to do.
  const fs::path glb = dir / "mo_triangles.glb";
  auto once = voxdag::detail::rewrite_gltf(read_bytes(glb), glb, 1 << 20);
  ASSERT_TRUE(once && *once) << (once ? "nothing rewritten" : once.error().to_string());
  auto twice = voxdag::detail::rewrite_gltf(**once, glb, 1 << 20);
  ASSERT_TRUE(twice) << twice.error().to_string();
  EXPECT_FALSE(*twice);
  // The plain file is not rewritten at all.
  EXPECT_FALSE(voxdag::detail::gltf_mentions_extensions(dir / "plain.gltf", 1 << 20));
  const Bytes mo = read_bytes(dir / "mo_triangles.glb");
  EXPECT_TRUE(voxdag::detail::gltf_mentions_extensions(dir / "mo_triangles.glb", 1 << 20));
  auto plain =
      voxdag::detail::rewrite_gltf(read_bytes(dir / "plain.gltf"), dir / "plain.gltf", 1 << 20);
  ASSERT_TRUE(plain) << plain.error().to_string();
  EXPECT_FALSE(*plain);
}

TEST(Meshopt, QuantizedTwinsVoxelizeLikeThePlainFile) {
  voxdag::test::TempDir dir;
  save(height_field(false, false), dir / "plain.gltf");
  const voxdag::VoxelSet want = voxelize(dir / "plain.gltf");
  // KHR_mesh_quantization alone (assimp 5.2 would copy the integers into floats bit for bit).
  save(height_field(true, false), dir / "quantized.gltf");
  expect_same(want, voxelize(dir / "quantized.gltf"), true, "quantized.gltf");
  save(height_field(true, true), dir / "quantized.glb");
  expect_same(want, voxelize(dir / "quantized.glb"), true, "quantized.glb");
  // Both, as gltfpack writes them (normals octahedral-filtered).
  save(test_converter(height_field(true, true)), dir / "mo_quantized.glb");
  expect_same(want, voxelize(dir / "mo_quantized.glb"), true, "mo_quantized.glb");
  save(test_converter(height_field(true, false), {.triangles = false}), dir / "mo_quantized.gltf");
  expect_same(want, voxelize(dir / "mo_quantized.gltf"), true, "mo_quantized.gltf");
}

TEST(Meshopt, SparseQuantizedPositions) {
  voxdag::test::TempDir dir;
  save(height_field(false, false), dir / "plain.gltf");
  const voxdag::VoxelSet want = voxelize(dir / "plain.gltf");
  // The quantized twin with vertex 5's position zeroed in the base data and restored by a
  // sparse substitution.
  Asset q = height_field(true, false);
  const std::size_t pa = q.j["meshes"][0]["primitives"][0]["attributes"]["POSITION"];
  const json& view = q.j["bufferViews"][q.j["accessors"][pa]["bufferView"].get<std::size_t>()];
  std::uint8_t* p5 = q.bin.data() + view["byteOffset"].get<std::size_t>() + 5 * 8;
  std::uint16_t v5[3];
  std::memcpy(v5, p5, 6);
  std::memset(p5, 0, 6);
  const std::uint8_t index = 5;
  const std::size_t iv = q.add_view(&index, 1), vv = q.add_view(v5, 6);
  q.j["accessors"][pa]["sparse"] = {{"count", 1},
                                    {"indices", {{"bufferView", iv}, {"componentType", 5121}}},
                                    {"values", {{"bufferView", vv}}}};
  save(q, dir / "sparse.gltf");
  expect_same(want, voxelize(dir / "sparse.gltf"), true, "sparse.gltf");
}

// A compressed and quantized GLB kept in tests/data (also a fuzz seed): made once by this
// test's converter, so that a change of the encoder cannot hide a decoder regression.
// VOXDAG_REGENERATE=1 rewrites it.
TEST(Meshopt, GoldenFileDecodes) {
  const fs::path golden = voxdag::test::test_data() / "voxelize" / "meshopt_quantized.glb";
  if (std::getenv("VOXDAG_REGENERATE")) save(test_converter(height_field(true, true)), golden);
  voxdag::test::TempDir dir;
  save(height_field(false, false), dir / "plain.gltf");
  expect_same(voxelize(dir / "plain.gltf"), voxelize(golden), true, golden.string());
  EXPECT_TRUE(voxdag::detail::gltf_mentions_extensions(golden, 1 << 20));
}

// ------------------------------------------------------------------------------ rejects

// Edits of a compressed GLB (good: test_converter's quantized height field) that must be
// rejected: the error code and words of each.
struct Hostile {
  const char* name;
  std::function<void(Asset&)> edit;
  ErrorCode code;
  std::string words;
};
std::vector<Hostile> hostile_edits(const Asset& good) {
  // The first compressed view (POSITION, ATTRIBUTES) and the index view (TRIANGLES).
  std::size_t attr = 0, attr4 = 0, tri = 0;
  for (std::size_t v = 0; v < good.j["bufferViews"].size(); ++v) {
    const json& e = good.j["bufferViews"][v].value("extensions", json::object());
    if (!e.contains("EXT_meshopt_compression")) continue;
    const std::string mode = e["EXT_meshopt_compression"]["mode"];
    if (mode == "ATTRIBUTES" && !attr) attr = v + 1;
    if (mode == "ATTRIBUTES" && e["EXT_meshopt_compression"]["byteStride"] == 4) attr4 = v;
    if (mode == "TRIANGLES") tri = v + 1;
  }
  EXPECT_TRUE(attr && tri);
  --attr, --tri;
  auto ext = [](Asset& a, std::size_t v) -> json& {
    return a.j["bufferViews"][v]["extensions"]["EXT_meshopt_compression"];
  };
  const std::string av = fmt::format("bufferView {}", attr), tv = fmt::format("bufferView {}", tri);
  return {
      {"truncated_view",
       [=](Asset& a) { ext(a, attr)["byteLength"] = ext(a, attr)["byteLength"].get<int>() - 20; },
       ErrorCode::kCorrupt, av},
      {"past_buffer", [=](Asset& a) { ext(a, attr)["byteOffset"] = a.bin.size() - 8; },
       ErrorCode::kCorrupt, av + ": compressed bytes"},
      {"huge_offset", [=](Asset& a) { ext(a, attr)["byteOffset"] = ~std::uint64_t{0}; },
       ErrorCode::kCorrupt, "past the end of buffer"},
      {"bad_mode", [=](Asset& a) { ext(a, attr)["mode"] = "STRIPS"; }, ErrorCode::kCorrupt,
       "mode 'STRIPS'"},
      {"bad_filter", [=](Asset& a) { ext(a, attr)["filter"] = "LZMA"; }, ErrorCode::kCorrupt,
       "filter 'LZMA'"},
      {"filter_on_indices", [=](Asset& a) { ext(a, tri)["filter"] = "OCTAHEDRAL"; },
       ErrorCode::kCorrupt, tv + ": filter OCTAHEDRAL with mode TRIANGLES"},
      {"quaternion_stride", [=](Asset& a) { ext(a, attr4)["filter"] = "QUATERNION"; },
       ErrorCode::kCorrupt, "filter QUATERNION with byteStride 4"},
      {"odd_stride", [=](Asset& a) { ext(a, attr)["byteStride"] = 6; }, ErrorCode::kCorrupt,
       "byteStride 6 is not a multiple of 4"},
      {"stride_300", [=](Asset& a) { ext(a, attr)["byteStride"] = 300; }, ErrorCode::kCorrupt,
       "byteStride 300"},
      {"index_stride_1", [=](Asset& a) { ext(a, tri)["byteStride"] = 1; }, ErrorCode::kCorrupt,
       "TRIANGLES byteStride 1 is not 2 or 4"},
      {"count_not_3n",
       [=](Asset& a) { ext(a, tri)["count"] = ext(a, tri)["count"].get<int>() - 1; },
       ErrorCode::kCorrupt, "not a multiple of 3"},
      {"count_zero", [=](Asset& a) { ext(a, attr)["count"] = 0; }, ErrorCode::kCorrupt,
       "count is 0"},
      {"count_overflow", [=](Asset& a) { ext(a, attr)["count"] = std::uint64_t{1} << 62; },
       ErrorCode::kTooLarge, "count 4611686018427387904 times byteStride 8"},
      {"count_mismatch",
       [=](Asset& a) { ext(a, attr)["count"] = ext(a, attr)["count"].get<int>() + 16; },
       ErrorCode::kCorrupt, "is not count"},
      {"negative_length", [=](Asset& a) { ext(a, attr)["byteLength"] = -5; }, ErrorCode::kCorrupt,
       "byteLength is not a non-negative integer"},
      {"missing_count", [=](Asset& a) { ext(a, attr).erase("count"); }, ErrorCode::kCorrupt,
       "has no count"},
      {"bad_buffer", [=](Asset& a) { ext(a, attr)["buffer"] = 7; }, ErrorCode::kCorrupt,
       "refers to buffers 7, which does not exist"},
      {"from_fallback", [=](Asset& a) { ext(a, attr)["buffer"] = 1; }, ErrorCode::kCorrupt,
       "which has no uri"},
      {"corrupt_header",
       [=](Asset& a) { a.bin[ext(a, attr)["byteOffset"].get<std::size_t>()] = 0x55; },
       ErrorCode::kCorrupt, av + ": ATTRIBUTES data does not decode"},
      {"newer_codec",
       [=](Asset& a) { a.bin[ext(a, attr)["byteOffset"].get<std::size_t>()] = 0xa1; },
       ErrorCode::kCorrupt, "codec version 1 is newer"},
      {"corrupt_indices",
       [=](Asset& a) { a.bin[ext(a, tri)["byteOffset"].get<std::size_t>()] = 0x00; },
       ErrorCode::kCorrupt, tv + ": TRIANGLES data does not decode"},
      {"plain_view_of_fallback", [=](Asset& a) { a.j["bufferViews"].back()["buffer"] = 1; },
       ErrorCode::kCorrupt, "reads buffer 1, which has no uri"},
      {"bad_component_type", [=](Asset& a) { a.j["accessors"][0]["componentType"] = 5130; },
       ErrorCode::kCorrupt, "accessor 0: componentType 5130"},
      {"accessor_past_view", [=](Asset& a) { a.j["accessors"][0]["byteOffset"] = 4000; },
       ErrorCode::kCorrupt, "lie past the end of bufferView"},
  };
}

TEST(Meshopt, HostileFilesAreClearErrors) {
  voxdag::test::TempDir dir;
  const Asset good = test_converter(height_field(true, true));
  save(good, dir / "good.glb");
  ASSERT_GT(voxelize(dir / "good.glb").size(), 1000u);
  const std::vector<Hostile> cases = hostile_edits(good);
  EXPECT_EQ(cases.size(), 24u);
  for (const Hostile& c : cases) {
    SCOPED_TRACE(c.name);
    Asset a = good;
    c.edit(a);
    const fs::path p = dir / (std::string(c.name) + ".glb");
    save(a, p);
    auto r = voxdag::load_mesh(p);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, c.code) << r.error().to_string();
    EXPECT_NE(r.error().message.find(c.words), std::string::npos) << r.error().to_string();
    EXPECT_EQ(r.error().file, p.string());
    EXPECT_EQ(r.error().to_string().find('\n'), std::string::npos);
  }
  // A .gltf whose compressed .bin is missing, and a GLB cut short.
  save(test_converter(height_field(false, false)), dir / "missing.gltf");
  fs::remove(dir / "missing.bin");
  auto r = voxdag::load_mesh(dir / "missing.gltf");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kIo);
  EXPECT_NE(r.error().to_string().find("missing.bin"), std::string::npos) << r.error().to_string();
  Bytes cut = read_bytes(dir / "good.glb");
  cut.resize(cut.size() / 2);
  write_bytes(dir / "cut.glb", cut);
  r = voxdag::load_mesh(dir / "cut.glb");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kTruncated) << r.error().to_string();
}

// The mesh rejection corpus, tests/data/voxelize/reject_meshopt/: a few of the hostile edits
// kept as files (made by VOXDAG_REGENERATE=1 from the golden asset), each failing as
// expected.json says.
TEST(Meshopt, RejectCorpus) {
  const fs::path dir = voxdag::test::test_data() / "voxelize" / "reject_meshopt";
  if (std::getenv("VOXDAG_REGENERATE")) {
    fs::create_directories(dir);
    const Asset good = test_converter(height_field(true, true));
    json manifest = json::object();
    for (const Hostile& h : hostile_edits(good)) {
      const std::string name = h.name;
      if (name != "truncated_view" && name != "bad_mode" && name != "count_overflow" &&
          name != "corrupt_header" && name != "plain_view_of_fallback")
        continue;
      Asset a = good;
      h.edit(a);
      save(a, dir / ("meshopt_" + name + ".glb"));
      manifest["meshopt_" + name + ".glb"] = {{"code", voxdag::error_code_name(h.code)},
                                              {"message", h.words}};
    }
    write_text(dir / "expected.json", manifest.dump(2) + "\n");
  }
  const Bytes text = read_bytes(dir / "expected.json");
  const json manifest = json::parse(text.begin(), text.end());
  ASSERT_EQ(manifest.size(), 5u);
  for (const auto& [name, want] : manifest.items()) {
    SCOPED_TRACE(name);
    auto r = voxdag::load_mesh(dir / name);
    ASSERT_FALSE(r);
    EXPECT_EQ(voxdag::error_code_name(r.error().code), want["code"].get<std::string>());
    EXPECT_NE(r.error().message.find(want["message"].get<std::string>()), std::string::npos)
        << r.error().to_string();
    EXPECT_EQ(r.error().file, (dir / name).string());
  }
}

// Random damage to the compressed file: rewrite_gltf and load_mesh answer, never crash.
RC_GTEST_PROP(Meshopt, RandomDamageNeverCrashes, ()) {
  static const Asset good = test_converter(height_field(true, true));
  static const Bytes glb = glb_bytes(good.j, good.bin);
  Bytes b = glb;
  const auto flips = *rc::gen::inRange(1, 20);
  const std::size_t json_end = 20 + u32(glb.data() + 12);
  for (int i = 0; i < flips; ++i) {
    // Mostly the binary chunk (the compressed streams), sometimes the JSON's digits.
    const bool in_json = *rc::gen::inRange(0, 4) == 0;
    const std::size_t at = in_json ? *rc::gen::inRange<std::size_t>(20, json_end)
                                   : *rc::gen::inRange<std::size_t>(json_end + 8, b.size());
    if (in_json) {
      if (std::isdigit(b[at])) b[at] = static_cast<std::uint8_t>('0' + *rc::gen::inRange(0, 10));
    } else {
      b[at] = *rc::gen::arbitrary<std::uint8_t>();
    }
  }
  if (*rc::gen::inRange(0, 4) == 0) b.resize(*rc::gen::inRange<std::size_t>(0, b.size()));
  (void)voxdag::detail::rewrite_gltf(b, "damaged.glb", 1 << 26);
  // And the whole loader (assimp reading what the rewrite made of it).
  static voxdag::test::TempDir dir;
  write_bytes(dir / "damaged.glb", b);
  auto r = voxdag::load_mesh(dir / "damaged.glb");
  if (!r) RC_ASSERT(r.error().to_string().find('\n') == std::string::npos);
}

// ------------------------------------------------------------------------------ CLI, real models

TEST(Meshopt, CliBuildsACompressedGlb) {
  voxdag::test::TempDir dir;
  save(test_converter(height_field(true, true)), dir / "x.glb");
  save(height_field(false, false), dir / "plain.gltf");
  for (const char* in : {"x.glb", "plain.gltf"}) {
    const std::string cmd =
        fmt::format("{} build -q --resolution 64 {} -o {}.vdag >/dev/null 2>{}", VOXDAG_CLI,
                    (dir / in).string(), (dir / in).string(), (dir / "err.txt").string());
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  // The same DAG and colors (the files differ in META: source name, timings).
  auto got = voxdag::read_vdag(dir / "x.glb.vdag"),
       want = voxdag::read_vdag(dir / "plain.gltf.vdag");
  ASSERT_TRUE(got && want);
  EXPECT_GT(want->dag.voxel_count(), 1000u);
  EXPECT_EQ(got->dag.voxel_count(), want->dag.voxel_count());
  EXPECT_EQ(got->dag.nodes_per_level(), want->dag.nodes_per_level());
  EXPECT_EQ(got->dag.byte_size(), want->dag.byte_size());
  EXPECT_TRUE(got->color_payload == want->color_payload);
}

// The shared models, converted by test_converter, voxelize to the same voxels at 256³ (the
// jungle: 64 external textures resolved against their folder; assimp reads the rewrite from
// memory). Index views as INDICES (exact) give the same colors too; as TRIANGLES the encoder may
// rotate a triangle's corners (winding kept), which can move a color by rounding.
TEST(MeshoptReal, SharedModelsConvertedGiveTheSameVoxels) {
  VOXDAG_REQUIRE_SHARED_DATA();
  voxdag::test::TempDir dir;
  const fs::path mesh = voxdag::test::shared_data() / "mesh";
  for (const char* name : {"small/BoxTextured.glb", "small/CesiumMilkTruck.glb", "small/Duck.glb",
                           "jungle/scene.gltf"}) {
    SCOPED_TRACE(name);
    const voxdag::VoxelSet want = voxelize(mesh / name, 256);
    const Asset plain = load(mesh / name);
    for (const bool triangles : {true, false}) {
      const fs::path out = dir / (fs::path(name).stem().string() + "_meshopt.glb");
      save(test_converter(plain, {.triangles = triangles}), out);
      const voxdag::VoxelSet got = voxelize(out, 256);
      EXPECT_EQ(got.size(), want.size());
      EXPECT_EQ(got.codes, want.codes);
      std::size_t same = 0;
      for (std::size_t i = 0; i < std::min(got.size(), want.size()); ++i)
        same += got.colors[i] == want.colors[i];
      if (triangles) {
        EXPECT_GE(same, want.size() - want.size() / 1000);
      } else {
        EXPECT_EQ(same, want.size());
      }
      fmt::print(
          "{} {}: {} voxels at 256^3 ({} plain), {} of them the same color; {} -> {} bytes\n", name,
          triangles ? "TRIANGLES" : "INDICES", got.size(), want.size(), same,
          glb_bytes(plain.j, plain.bin).size(), fs::file_size(out));
    }
  }
}
