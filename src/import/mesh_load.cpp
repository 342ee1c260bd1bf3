// Mesh loading through assimp: scene graph flattening, materials, texture decoding.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <string>

#include <assimp/DefaultIOSystem.h>
#include <assimp/GltfMaterial.h>
#include <assimp/MemoryIOWrapper.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include "core/bytes.hpp"
#include "import/gltf_meshopt.hpp"
#include "import/image_decode.hpp"
#include "voxdag/io.hpp"
#include "voxdag/mesh.hpp"

namespace voxdag {
namespace {

namespace fs = std::filesystem;
using detail::uri_decode;

constexpr unsigned kMaxNodeDepth = 512;

// One line: assimp messages sometimes carry newlines.
std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && (s.back() == ' ' || s.back() == '.')) s.pop_back();
  return s;
}

// Without leading and trailing white space (PLY comments carry trailing blanks).
std::string trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  std::size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

float srgb_to_linear_f(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

WrapMode to_wrap(aiTextureMapMode m) {
  switch (m) {
    case aiTextureMapMode_Clamp:
    case aiTextureMapMode_Decal:
      return WrapMode::kClamp;
    case aiTextureMapMode_Mirror:
      return WrapMode::kMirror;
    default:
      return WrapMode::kRepeat;
  }
}

// KHR_texture_transform parameters in glTF's own convention.
struct UvTransform {
  float offset[2] = {0, 0};
  float scale[2] = {1, 1};
  float rotation = 0;
  bool identity = true;
};

// assimp 5.2's glTF importer folds offset/rotation/scale into an aiUVTransform meant for its
// flipped (bottom-left origin) coordinates; this inverts that folding to recover the glTF values.
UvTransform from_assimp_gltf(const aiUVTransform& t) {
  UvTransform u;
  u.scale[0] = t.mScaling.x;
  u.scale[1] = t.mScaling.y;
  u.rotation = -t.mRotation;
  const float rc = std::cos(u.rotation), rs = std::sin(u.rotation);
  u.offset[0] = t.mTranslation.x - 0.5f * u.scale[0] * (-rc + rs + 1.0f);
  u.offset[1] = 0.5f * u.scale[1] * (rs + rc - 1.0f) + 1.0f - u.scale[1] - t.mTranslation.y;
  u.identity =
      u.scale[0] == 1 && u.scale[1] == 1 && u.rotation == 0 && u.offset[0] == 0 && u.offset[1] == 0;
  return u;
}

// The KHR_texture_transform formula: uv' = T · R · S · uv, with R rotating counter-clockwise in
// glTF's top-left-origin space.
void apply_transform(const UvTransform& t, float& u, float& v) {
  if (t.identity) return;
  const float su = u * t.scale[0], sv = v * t.scale[1];
  const float rc = std::cos(t.rotation), rs = std::sin(t.rotation);
  u = rc * su + rs * sv + t.offset[0];
  v = -rs * su + rc * sv + t.offset[1];
}

// assimp 5.2's glTF importer silently drops triangles whose indices are out of range. The JSON
// says how many each TRIANGLES primitive declares, and assimp makes one aiMesh per primitive in
// file order, so comparing the counts exposes the drop. Returns the JSON text of a .gltf or the
// JSON chunk of a .glb; empty when it cannot be found (the check is then skipped).
std::string gltf_json(const fs::path& path, std::uint64_t max_bytes) {
  auto bytes = read_file_bytes(path, max_bytes);
  if (!bytes) return {};
  const std::vector<std::uint8_t>& b = *bytes;
  if (b.size() >= 20 && b[0] == 'g' && b[1] == 'l' && b[2] == 'T' && b[3] == 'F') {
    auto u32 = [&](std::size_t o) { return bytes::load_le<std::uint32_t>(b.data() + o); };
    const std::uint32_t len = u32(12), type = u32(16);
    if (type != 0x4E4F534Au || len > b.size() - 20) return {};
    return std::string(b.begin() + 20, b.begin() + 20 + len);
  }
  return std::string(b.begin(), b.end());
}

Result<void> check_gltf_faces(const fs::path& path, const aiScene* scene, std::uint64_t max_bytes) {
  const std::string text = gltf_json(path, max_bytes);
  if (text.empty()) return {};
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("meshes") || !j["meshes"].is_array())
    return {};
  const auto& accessors = j.contains("accessors") ? j["accessors"] : nlohmann::json::array();
  if (!accessors.is_array()) return {};
  // assimp orders its meshes its own way, so compare totals; only files whose primitives are
  // all TRIANGLES are checked.
  auto count_of = [&](const nlohmann::json& index) -> std::int64_t {
    if (!index.is_number_unsigned()) return -1;
    const std::size_t i = index.get<std::size_t>();
    if (i >= accessors.size() || !accessors[i].is_object() || !accessors[i].contains("count") ||
        !accessors[i]["count"].is_number_unsigned()) {
      return -1;
    }
    return static_cast<std::int64_t>(accessors[i]["count"].get<std::uint64_t>() & 0xffffffffffff);
  };
  std::uint64_t declared = 0;
  for (const auto& mesh : j["meshes"]) {
    if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array())
      return {};
    for (const auto& prim : mesh["primitives"]) {
      if (!prim.is_object() || prim.value("mode", 4) != 4) return {};
      std::int64_t n = -1;
      if (prim.contains("indices")) {
        n = count_of(prim["indices"]);
      } else if (prim.contains("attributes") && prim["attributes"].is_object() &&
                 prim["attributes"].contains("POSITION")) {
        n = count_of(prim["attributes"]["POSITION"]);
      }
      if (n < 0) return {};
      declared += static_cast<std::uint64_t>(n) / 3;
    }
  }
  std::uint64_t got = 0;
  for (unsigned k = 0; k < scene->mNumMeshes; ++k)
    got += scene->mMeshes[k] ? scene->mMeshes[k]->mNumFaces : 0;
  if (got < declared) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("{} of {} declared triangles have vertex indices out of range",
                            declared - got, declared),
                path.string());
  }
  return {};
}

// Serves one file from memory (a glTF rewritten without EXT_meshopt_compression /
// KHR_mesh_quantization) and every other from disk, so that the buffers and images it names
// resolve against the original file's folder.
class OverlayIOSystem : public Assimp::DefaultIOSystem {
 public:
  OverlayIOSystem(std::string name, std::vector<std::uint8_t> bytes)
      : name_(std::move(name)), bytes_(std::move(bytes)) {}
  bool Exists(const char* file) const override {
    return name_ == file || Assimp::DefaultIOSystem::Exists(file);
  }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (name_ == file) return new Assimp::MemoryIOStream(bytes_.data(), bytes_.size());
    return Assimp::DefaultIOSystem::Open(file, mode);
  }

 private:
  std::string name_;
  std::vector<std::uint8_t> bytes_;
};

struct MaterialInfo {
  unsigned uv_channel = 0;
  UvTransform transform;
  std::string texture_key;  // empty when none
};

struct TextureJob {
  std::string key;   // "*N" or a resolved path
  std::string name;  // as written in the model, for messages
  const aiTexture* embedded = nullptr;
  fs::path file;
  Result<Image> result = fail(ErrorCode::kIo, "not decoded");
};

class Loader {
 public:
  Loader(const fs::path& path, const MeshLoadSettings& s) : path_(path), settings_(s) {
    const std::string e = lower_extension(path);
    gltf_ = e == ".gltf" || e == ".glb";
  }

  Result<Mesh> run();

 private:
  void warn(std::string msg) {
    spdlog::warn("{}: {}", path_.string(), msg);
    mesh_.warnings.push_back(std::move(msg));
  }
  void load_materials(const aiScene* scene);
  void load_alpha(const aiMaterial* am, Material& mat);
  void decode_textures();
  Result<void> walk(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent,
                    unsigned depth);
  Result<void> add_mesh(const aiMesh* m, unsigned mesh_index, const aiMatrix4x4& xf);

  fs::path path_;
  MeshLoadSettings settings_;
  bool gltf_ = false;
  Mesh mesh_;
  std::vector<MaterialInfo> info_;
  std::vector<TextureJob> jobs_;
  std::map<std::string, std::size_t> job_index_;
};

// The material's alpha mode (mesh.hpp, AlphaMode): glTF alphaMode and alphaCutoff; OBJ/MTL's
// dissolve 0 < d < 1 (assimp's opacity) makes a kBlend material of alpha d (opacity 0 is taken
// for the MTL Tr ambiguity and ignored with a warning), and an opacity map
// (map_d) that is the diffuse texture itself a kBlend one of the texture's alpha. Another map_d
// file is not merged into the base color's alpha: a warning says so.
void Loader::load_alpha(const aiMaterial* am, Material& mat) {
  if (gltf_) {
    aiString mode;
    if (am->Get(AI_MATKEY_GLTF_ALPHAMODE, mode) != AI_SUCCESS) return;
    const std::string m = mode.C_Str();
    if (m == "MASK") {
      mat.alpha_mode = AlphaMode::kMask;
      float cutoff = 0.5f;
      if (am->Get(AI_MATKEY_GLTF_ALPHACUTOFF, cutoff) == AI_SUCCESS && std::isfinite(cutoff)) {
        mat.alpha_cutoff = std::clamp(cutoff, 0.0f, 1.0f);
      }
    } else if (m == "BLEND") {
      mat.alpha_mode = AlphaMode::kBlend;
    }
    return;
  }
  float d = 1;
  if (am->Get(AI_MATKEY_OPACITY, d) == AI_SUCCESS && std::isfinite(d) && d < 1) {
    if (d > 0) {
      mat.base_color[3] = d;
      mat.alpha_mode = AlphaMode::kBlend;
    } else {
      // MTL's "Tr" means transparency to some exporters and opacity to others (MeshLab writes
      // "Tr 1" for opaque): a wholly invisible material is taken for that mistake.
      warn(fmt::format("material '{}' has opacity 0 (MTL d 0 or Tr 1); taken as opaque", mat.name));
    }
  }
  aiString opacity, diffuse;
  if (am->GetTexture(aiTextureType_OPACITY, 0, &opacity) == AI_SUCCESS) {
    const bool same = am->GetTexture(aiTextureType_DIFFUSE, 0, &diffuse) == AI_SUCCESS &&
                      trim(opacity.C_Str()) == trim(diffuse.C_Str());
    if (same) {
      mat.alpha_mode = AlphaMode::kBlend;
    } else {
      warn(
          fmt::format("opacity map '{}' of material '{}' is not applied (only a map_d that is "
                      "the diffuse texture itself, or d, give alpha)",
                      trim(opacity.C_Str()), mat.name));
    }
  }
}

void Loader::load_materials(const aiScene* scene) {
  const fs::path dir = path_.parent_path();
  // A texture reference as written in the model: the file it names, relative to the model's
  // folder, also URI-decoded, also by its bare file name; empty when none exists.
  auto resolve = [&](const std::string& written) -> fs::path {
    std::string p = written;
    std::replace(p.begin(), p.end(), '\\', '/');
    std::vector<fs::path> candidates = {dir / p, dir / uri_decode(p), dir / fs::path(p).filename(),
                                        dir / fs::path(uri_decode(p)).filename()};
    if (fs::path(p).is_absolute()) candidates.insert(candidates.begin(), fs::path(p));
    std::error_code ec;
    for (const fs::path& cand : candidates)
      if (fs::is_regular_file(cand, ec)) return cand;
    return {};
  };
  std::set<std::string> warned;
  for (unsigned i = 0; i < scene->mNumMaterials; ++i) {
    const aiMaterial* am = scene->mMaterials[i];
    Material mat;
    MaterialInfo info;
    aiString name;
    if (am->Get(AI_MATKEY_NAME, name) == AI_SUCCESS) mat.name = name.C_Str();
    aiColor4D c(1, 1, 1, 1);
    if (am->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS ||
        am->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS) {
      mat.base_color = {c.r, c.g, c.b, c.a};
      for (float& f : mat.base_color)
        if (!std::isfinite(f)) f = 1;
    }
    load_alpha(am, mat);
    aiTextureType type = aiTextureType_NONE;
    if (am->GetTextureCount(aiTextureType_BASE_COLOR) > 0) {
      type = aiTextureType_BASE_COLOR;
    } else if (am->GetTextureCount(aiTextureType_DIFFUSE) > 0) {
      type = aiTextureType_DIFFUSE;
    }
    if (type != aiTextureType_NONE) {
      aiString tex;
      unsigned uvindex = 0;
      aiTextureMapMode modes[2] = {aiTextureMapMode_Wrap, aiTextureMapMode_Wrap};
      if (am->GetTexture(type, 0, &tex, nullptr, &uvindex, nullptr, nullptr, modes) == AI_SUCCESS) {
        int src = 0;
        if (am->Get(AI_MATKEY_UVWSRC(type, 0), src) == AI_SUCCESS && src >= 0 &&
            src < AI_MAX_NUMBER_OF_TEXTURECOORDS) {
          info.uv_channel = static_cast<unsigned>(src);
        }
        int mu = aiTextureMapMode_Wrap, mv = aiTextureMapMode_Wrap;
        if (am->Get(AI_MATKEY_MAPPINGMODE_U(type, 0), mu) == AI_SUCCESS)
          mat.wrap_u = to_wrap(static_cast<aiTextureMapMode>(mu));
        if (am->Get(AI_MATKEY_MAPPINGMODE_V(type, 0), mv) == AI_SUCCESS)
          mat.wrap_v = to_wrap(static_cast<aiTextureMapMode>(mv));
        aiUVTransform t;
        if (gltf_ && am->Get(AI_MATKEY_UVTRANSFORM(type, 0), t) == AI_SUCCESS) {
          info.transform = from_assimp_gltf(t);
        }
        const std::string written = trim(tex.C_Str());
        TextureJob job;
        job.name = written;
        if (const aiTexture* emb = scene->GetEmbeddedTexture(written.c_str())) {
          job.embedded = emb;
          job.key = "embedded:" + written;
        } else {
          job.file = resolve(written);
          if (job.file.empty()) {
            warned.insert(written);
            warn(
                fmt::format("texture '{}' of material '{}' not found; using its base color "
                            "factor",
                            written, mat.name));
          } else {
            job.key = "file:" + job.file.lexically_normal().string();
          }
        }
        if (!job.key.empty()) {
          info.texture_key = job.key;
          if (!job_index_.count(job.key)) {
            job_index_[job.key] = jobs_.size();
            jobs_.push_back(std::move(job));
          }
        }
      }
    }
    // Maps we do not use (normal, metallic-roughness, ...) are only checked for existence, so
    // that a model with missing files says so.
    for (int tt = aiTextureType_DIFFUSE; tt <= aiTextureType_TRANSMISSION; ++tt) {
      const auto type_t = static_cast<aiTextureType>(tt);
      for (unsigned k = 0; k < am->GetTextureCount(type_t); ++k) {
        aiString other;
        if (am->GetTexture(type_t, k, &other) != AI_SUCCESS) continue;
        const std::string w = trim(other.C_Str());
        if (w.empty() || w[0] == '*' || warned.count(w) || scene->GetEmbeddedTexture(w.c_str()))
          continue;
        if (resolve(w).empty()) {
          warned.insert(w);
          warn(fmt::format("{} texture '{}' of material '{}' not found (not needed for colors)",
                           aiTextureTypeToString(type_t), w, mat.name));
        }
      }
    }
    mesh_.materials.push_back(std::move(mat));
    info_.push_back(std::move(info));
  }
  if (mesh_.materials.empty()) {
    mesh_.materials.push_back(Material{"default", {1, 1, 1, 1}, -1});
    info_.push_back({});
  }
}

void Loader::decode_textures() {
  const std::uint64_t max_texels = settings_.max_texels;
  const std::uint64_t max_bytes = settings_.max_file_bytes;
  tbb::parallel_for(std::size_t{0}, jobs_.size(), [&](std::size_t i) {
    TextureJob& job = jobs_[i];
    if (job.embedded) {
      const aiTexture* t = job.embedded;
      if (t->mHeight == 0) {
        if (!t->pcData || t->mWidth == 0) {
          job.result = fail(ErrorCode::kCorrupt, "embedded texture has no data", job.name);
          return;
        }
        job.result = detail::decode_image(
            {reinterpret_cast<const std::uint8_t*>(t->pcData), t->mWidth}, job.name, max_texels);
      } else {
        const std::uint64_t n = std::uint64_t{t->mWidth} * t->mHeight;
        if (!t->pcData || n > max_texels) {
          job.result =
              fail(ErrorCode::kTooLarge, "embedded raw texture too large or empty", job.name);
          return;
        }
        Image img;
        img.width = t->mWidth;
        img.height = t->mHeight;
        img.name = job.name;
        img.rgba.resize(n * 4);
        for (std::uint64_t k = 0; k < n; ++k) {
          const aiTexel& x = t->pcData[k];
          img.rgba[4 * k + 0] = x.r;
          img.rgba[4 * k + 1] = x.g;
          img.rgba[4 * k + 2] = x.b;
          img.rgba[4 * k + 3] = x.a;
        }
        job.result = std::move(img);
      }
    } else {
      auto bytes = read_file_bytes(job.file, max_bytes);
      if (!bytes) {
        job.result = tl::unexpected(bytes.error());
        return;
      }
      job.result = detail::decode_image(*bytes, job.file.string(), max_texels);
    }
  });
  std::map<std::string, std::int32_t> image_of;
  for (TextureJob& job : jobs_) {
    if (job.result) {
      image_of[job.key] = static_cast<std::int32_t>(mesh_.images.size());
      mesh_.images.push_back(std::move(*job.result));
    } else {
      warn(fmt::format("texture '{}' unusable ({}); using the base color factor", job.name,
                       job.result.error().to_string()));
    }
  }
  for (std::size_t i = 0; i < info_.size(); ++i) {
    auto it = image_of.find(info_[i].texture_key);
    if (!info_[i].texture_key.empty() && it != image_of.end())
      mesh_.materials[i].texture = it->second;
  }
}

Result<void> Loader::add_mesh(const aiMesh* m, unsigned mesh_index, const aiMatrix4x4& xf) {
  if (!m->mVertices && m->mNumVertices > 0) {
    return fail(ErrorCode::kCorrupt, fmt::format("mesh {} has no vertex positions", mesh_index),
                path_.string());
  }
  const unsigned mat = m->mMaterialIndex < mesh_.materials.size() ? m->mMaterialIndex : 0;
  const MaterialInfo& info = info_[mat];
  const aiVector3D* uvs = m->mTextureCoords[info.uv_channel];
  if (!uvs) uvs = m->mTextureCoords[0];
  const aiColor4D* colors = m->mColors[0];
  for (unsigned f = 0; f < m->mNumFaces; ++f) {
    const aiFace& face = m->mFaces[f];
    if (face.mNumIndices != 3 || !face.mIndices) continue;  // points and lines
    if (mesh_.triangles.size() >= settings_.max_triangles) {
      return fail(ErrorCode::kTooLarge,
                  fmt::format("more than {} triangles", settings_.max_triangles), path_.string());
    }
    MeshTriangle t;
    t.material = mat;
    for (int k = 0; k < 3; ++k) {
      const unsigned idx = face.mIndices[k];
      if (idx >= m->mNumVertices) {
        return fail(ErrorCode::kCorrupt,
                    fmt::format("mesh {} face {} index {} out of range ({} vertices)", mesh_index,
                                f, idx, m->mNumVertices),
                    path_.string());
      }
      const aiVector3D& v = m->mVertices[idx];
      if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) {
        return fail(ErrorCode::kCorrupt,
                    fmt::format("mesh {} vertex {} position is not finite", mesh_index, idx),
                    path_.string());
      }
      const aiVector3D w = xf * v;
      if (!std::isfinite(w.x) || !std::isfinite(w.y) || !std::isfinite(w.z)) {
        return fail(ErrorCode::kCorrupt,
                    fmt::format("mesh {} vertex {} is not finite after its node transform",
                                mesh_index, idx),
                    path_.string());
      }
      t.p[k] = {w.x, w.y, w.z};
      if (uvs) {
        float u = uvs[idx].x, vv = 1.0f - uvs[idx].y;  // assimp has a bottom-left origin
        if (!std::isfinite(u) || !std::isfinite(vv)) u = vv = 0;
        apply_transform(info.transform, u, vv);
        t.uv[k] = {u, vv};
      }
      if (colors) {
        const aiColor4D& c = colors[idx];
        std::array<float, 4> lin = {c.r, c.g, c.b, c.a};
        for (float& x : lin)
          if (!std::isfinite(x)) x = 1;
        if (!gltf_) {
          for (int j = 0; j < 3; ++j) lin[j] = srgb_to_linear_f(lin[j]);
        }
        for (float& x : lin) x = std::clamp(x, 0.0f, 1.0f);
        t.color[k] = lin;
      }
    }
    mesh_.triangles.push_back(t);
  }
  return {};
}

Result<void> Loader::walk(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent,
                          unsigned depth) {
  if (depth > kMaxNodeDepth) {
    return fail(ErrorCode::kCorrupt, fmt::format("scene graph deeper than {} nodes", kMaxNodeDepth),
                path_.string());
  }
  const aiMatrix4x4 xf = parent * node->mTransformation;
  for (unsigned i = 0; i < node->mNumMeshes; ++i) {
    const unsigned mi = node->mMeshes[i];
    if (mi >= scene->mNumMeshes || !scene->mMeshes[mi]) {
      return fail(ErrorCode::kCorrupt, fmt::format("node references missing mesh {}", mi),
                  path_.string());
    }
    if (auto r = add_mesh(scene->mMeshes[mi], mi, xf); !r) return r;
  }
  for (unsigned i = 0; i < node->mNumChildren; ++i) {
    if (!node->mChildren[i]) continue;
    if (auto r = walk(scene, node->mChildren[i], xf, depth + 1); !r) return r;
  }
  return {};
}

Result<Mesh> Loader::run() {
  const std::string file = path_.string();
  std::error_code ec;
  if (!fs::is_regular_file(path_, ec)) {
    return fail(ErrorCode::kIo, "cannot open model file (missing or not a file)", file);
  }
  const std::uintmax_t size = fs::file_size(path_, ec);
  if (ec) return fail(ErrorCode::kIo, "cannot read model file size", file);
  if (size > settings_.max_file_bytes) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("model file of {} bytes exceeds the limit of {}", size,
                            settings_.max_file_bytes),
                file);
  }
  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_ANIMATIONS | aiComponent_BONEWEIGHTS |
                                  aiComponent_LIGHTS | aiComponent_CAMERAS);
  // EXT_meshopt_compression / KHR_mesh_quantization: assimp reads a plain rewrite, served from
  // memory under a name beside the original (files without them are read as they are).
  std::string read_name = file;
  if (gltf_ && detail::gltf_mentions_extensions(path_, settings_.max_file_bytes)) {
    auto bytes = read_file_bytes(path_, settings_.max_file_bytes);
    VOXDAG_RETURN_IF_ERROR(bytes);
    auto plain = detail::rewrite_gltf(*bytes, path_, settings_.max_file_bytes);
    VOXDAG_RETURN_IF_ERROR(plain);
    if (*plain) {
      read_name = file + ".plain.glb";
      importer.SetIOHandler(new OverlayIOSystem(read_name, std::move(**plain)));
    }
  }
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(read_name, aiProcess_Triangulate | aiProcess_RemoveComponent |
                                             aiProcess_ValidateDataStructure);
  } catch (const std::exception& e) {
    return fail(ErrorCode::kCorrupt, fmt::format("assimp: {}", one_line(e.what())), file);
  }
  if (!scene) {
    const std::string msg = one_line(importer.GetErrorString());
    return fail(ErrorCode::kCorrupt, fmt::format("assimp: {}", msg.empty() ? "import failed" : msg),
                file);
  }
  if (!scene->mRootNode) return fail(ErrorCode::kEmpty, "scene has no nodes", file);
  if (gltf_) {
    VOXDAG_RETURN_IF_ERROR(check_gltf_faces(path_, scene, settings_.max_file_bytes));
  }
  load_materials(scene);
  VOXDAG_RETURN_IF_ERROR(walk(scene, scene->mRootNode, aiMatrix4x4(), 0));
  if (mesh_.triangles.empty()) return fail(ErrorCode::kEmpty, "scene holds no triangles", file);
  decode_textures();
  return std::move(mesh_);
}

}  // namespace

std::array<std::array<float, 3>, 2> Mesh::bounds() const {
  if (triangles.empty()) return {};
  std::array<float, 3> lo = triangles[0].p[0], hi = lo;
  for (const MeshTriangle& t : triangles) {
    for (const auto& p : t.p) {
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], p[a]);
        hi[a] = std::max(hi[a], p[a]);
      }
    }
  }
  return {lo, hi};
}

Result<void> Mesh::validate() const {
  if (triangles.empty()) return fail(ErrorCode::kEmpty, "mesh has no triangles");
  if (materials.empty()) return fail(ErrorCode::kCorrupt, "mesh has no materials");
  for (std::size_t i = 0; i < images.size(); ++i) {
    const Image& im = images[i];
    if (im.width == 0 || im.height == 0 ||
        im.rgba.size() != std::size_t{im.width} * im.height * 4) {
      return fail(ErrorCode::kCorrupt, fmt::format("image {} ({}x{}) has {} bytes of pixels", i,
                                                   im.width, im.height, im.rgba.size()));
    }
  }
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const std::int32_t t = materials[i].texture;
    if (t < -1 || (t >= 0 && static_cast<std::size_t>(t) >= images.size())) {
      return fail(ErrorCode::kCorrupt, fmt::format("material {} references image {}", i, t));
    }
  }
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const MeshTriangle& t = triangles[i];
    if (t.material >= materials.size()) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("triangle {} references material {}", i, t.material));
    }
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(t.p[k][a])) {
          return fail(ErrorCode::kCorrupt, fmt::format("triangle {} has a non-finite corner", i));
        }
      }
      if (!std::isfinite(t.uv[k][0]) || !std::isfinite(t.uv[k][1])) {
        return fail(ErrorCode::kCorrupt, fmt::format("triangle {} has a non-finite uv", i));
      }
    }
  }
  return {};
}

Result<Mesh> load_mesh(const std::filesystem::path& path, const MeshLoadSettings& settings) {
  return Loader(path, settings).run();
}

}  // namespace voxdag
