// EXT_meshopt_compression decoding and KHR_mesh_quantization dequantization: a glTF rewritten as
// a plain GLB for assimp (see gltf_meshopt.hpp).
#include "import/gltf_meshopt.hpp"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include <fmt/format.h>
#include <meshoptimizer.h>
#include <nlohmann/json.hpp>

#include "core/bytes.hpp"
#include "voxdag/io.hpp"

namespace voxdag::detail {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Bytes = std::vector<std::uint8_t>;

constexpr const char* kMeshopt = "EXT_meshopt_compression";
constexpr const char* kQuantization = "KHR_mesh_quantization";
constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kChunkJson = 0x4E4F534A;
constexpr std::uint32_t kChunkBin = 0x004E4942;
constexpr int kFloat = 5126;
// A valid meshopt stream is at least 1/64 of its decoded size (attributes: 2 header bits per 16
// elements per byte; triangles and indices need more), so a larger ratio is refused before the
// output is allocated.
constexpr std::uint64_t kMaxRatio = 64;

struct Container {
  std::string_view json;
  std::optional<std::span<const std::uint8_t>> bin;
};

bool is_glb(std::span<const std::uint8_t> file) {
  return file.size() >= 4 && bytes::load_le<std::uint32_t>(file.data()) == kGlbMagic;
}

Result<Container> split(std::span<const std::uint8_t> file, const std::string& name) {
  Container c;
  if (!is_glb(file)) {
    c.json = std::string_view(reinterpret_cast<const char*>(file.data()), file.size());
    return c;
  }
  if (file.size() < 20) return fail(ErrorCode::kTruncated, "GLB shorter than its headers", name);
  if (bytes::load_le<std::uint32_t>(file.data() + 4) != 2)
    return fail(ErrorCode::kUnsupported, "GLB version is not 2", name, 4);
  const std::size_t total =
      std::min<std::size_t>(bytes::load_le<std::uint32_t>(file.data() + 8), file.size());
  std::size_t at = 12;
  for (int chunk = 0; at + 8 <= total; ++chunk) {
    const std::uint32_t len = bytes::load_le<std::uint32_t>(file.data() + at),
                        type = bytes::load_le<std::uint32_t>(file.data() + at + 4);
    if (len > total - at - 8) {
      return fail(ErrorCode::kTruncated,
                  fmt::format("GLB chunk of {} bytes runs past the end of the file", len), name,
                  static_cast<std::int64_t>(at));
    }
    const std::uint8_t* data = file.data() + at + 8;
    if (chunk == 0) {
      if (type != kChunkJson)
        return fail(ErrorCode::kCorrupt, "GLB's first chunk is not JSON", name, 16);
      c.json = std::string_view(reinterpret_cast<const char*>(data), len);
    } else if (chunk == 1 && type == kChunkBin) {
      c.bin = std::span<const std::uint8_t>(data, len);
    }
    at += 8 + std::size_t{len};
  }
  if (c.json.data() == nullptr) return fail(ErrorCode::kTruncated, "GLB has no JSON chunk", name);
  return c;
}

std::uint64_t component_size(int type) {
  switch (type) {
    case 5120:
    case 5121:
      return 1;
    case 5122:
    case 5123:
      return 2;
    case 5125:
    case kFloat:
      return 4;
    default:
      return 0;
  }
}

// One component of `type` at `p` as a float, normalized per glTF (signed: max(c / max, -1)).
float read_component(const std::uint8_t* p, int type, bool normalized) {
  switch (type) {
    case 5120: {
      const auto c = static_cast<std::int8_t>(p[0]);
      return normalized ? std::max(c / 127.0f, -1.0f) : c;
    }
    case 5121:
      return normalized ? p[0] / 255.0f : p[0];
    case 5122: {
      const auto c = bytes::load_le<std::int16_t>(p);
      return normalized ? std::max(c / 32767.0f, -1.0f) : c;
    }
    case 5123: {
      const auto c = bytes::load_le<std::uint16_t>(p);
      return normalized ? c / 65535.0f : c;
    }
    case 5125:
      return normalized ? static_cast<float>(bytes::load_le<std::uint32_t>(p) / 4294967295.0)
                        : static_cast<float>(bytes::load_le<std::uint32_t>(p));
    default:
      return bytes::load_le<float>(p);
  }
}

class Rewriter {
 public:
  Rewriter(json j, std::optional<std::span<const std::uint8_t>> bin, const fs::path& path,
           std::uint64_t max_bytes)
      : j_(std::move(j)),
        glb_bin_(bin),
        file_(path.string()),
        dir_(path.parent_path()),
        max_bytes_(max_bytes) {}

  Result<std::optional<Bytes>> run();

 private:
  template <class... A>
  tl::unexpected<Error> corrupt(fmt::format_string<A...> f, A&&... a) const {
    return fail(ErrorCode::kCorrupt, fmt::format(f, std::forward<A>(a)...), file_);
  }
  Result<std::uint64_t> get_uint(const json& obj, const char* key, const std::string& what,
                                 std::optional<std::uint64_t> fallback = std::nullopt) const;
  Result<const json*> element(const char* array, std::uint64_t index, const std::string& who) const;
  bool glb_body(std::uint64_t buffer) const;
  Result<std::span<const std::uint8_t>> buffer_bytes(std::uint64_t index, const std::string& who);
  Result<std::span<const std::uint8_t>> view_bytes(std::uint64_t view, const std::string& who);
  Result<void> reserve(std::uint64_t bytes, const std::string& what);
  std::size_t append(const std::uint8_t* data, std::size_t n);
  Result<void> decode_view(std::size_t v);
  Result<void> dequantize(std::size_t a);
  Result<void> renumber_buffers();
  void drop_extension_names();
  Bytes glb() const;

  json j_;
  std::optional<std::span<const std::uint8_t>> glb_bin_;
  std::string file_;
  fs::path dir_;
  std::uint64_t max_bytes_;
  std::map<std::uint64_t, Bytes> loaded_;  // external buffers read so far
  // Decoded views: offset and length in out_ (their JSON is rewritten only at the end, so that
  // plain views can still be told apart from decoded ones).
  std::map<std::uint64_t, std::pair<std::size_t, std::size_t>> decoded_;
  std::set<std::uint64_t> in_out_;  // views (decoded or new) that live in out_
  bool keep_bin_ = false;           // out_ starts with the input's GLB binary chunk
  Bytes out_;                       // the output's binary chunk
};

Result<std::uint64_t> Rewriter::get_uint(const json& obj, const char* key, const std::string& what,
                                         std::optional<std::uint64_t> fallback) const {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    if (fallback) return *fallback;
    return corrupt("{} has no {}", what, key);
  }
  if (!it->is_number_unsigned()) return corrupt("{}: {} is not a non-negative integer", what, key);
  return it->get<std::uint64_t>();
}

Result<const json*> Rewriter::element(const char* array, std::uint64_t index,
                                      const std::string& who) const {
  const auto it = j_.find(array);
  const std::size_t n = it != j_.end() && it->is_array() ? it->size() : 0;
  if (index >= n || !(*it)[index].is_object())
    return corrupt("{} refers to {} {}, which does not exist ({} of them)", who, array, index, n);
  return &(*it)[index];
}

bool Rewriter::glb_body(std::uint64_t buffer) const {
  if (!glb_bin_ || buffer != 0) return false;
  const auto it = j_.find("buffers");
  return it != j_.end() && it->is_array() && !it->empty() && (*it)[0].is_object() &&
         !(*it)[0].contains("uri");
}

Result<std::span<const std::uint8_t>> Rewriter::buffer_bytes(std::uint64_t index,
                                                             const std::string& who) {
  auto b = element("buffers", index, who);
  VOXDAG_RETURN_IF_ERROR(b);
  const std::string what = fmt::format("buffer {}", index);
  auto declared = get_uint(**b, "byteLength", what);
  VOXDAG_RETURN_IF_ERROR(declared);
  std::span<const std::uint8_t> bytes;
  if (glb_body(index)) {
    bytes = *glb_bin_;
  } else if (auto it = loaded_.find(index); it != loaded_.end()) {
    bytes = it->second;
  } else {
    const auto uri = (*b)->find("uri");
    if (uri == (*b)->end() || !uri->is_string()) {
      return corrupt("{} reads {}, which has no uri (a fallback placeholder holds no data)", who,
                     what);
    }
    const std::string u = uri->get<std::string>();
    if (u.rfind("data:", 0) == 0) {
      return fail(ErrorCode::kUnsupported,
                  fmt::format("{} reads {}, a data: URI; compressed or quantized data must be in "
                              "a .bin file or the GLB binary chunk",
                              who, what),
                  file_);
    }
    const fs::path bin = dir_ / uri_decode(u);
    std::error_code ec;
    if (fs::exists(bin, ec) && !fs::is_regular_file(bin, ec)) {  // a FIFO would block
      return fail(ErrorCode::kIo, fmt::format("{} reads {}: not a regular file", who, what),
                  bin.string());
    }
    auto r = read_file_bytes(bin, max_bytes_);
    VOXDAG_RETURN_IF_ERROR(r);
    bytes = loaded_.emplace(index, std::move(*r)).first->second;
  }
  if (bytes.size() < *declared) {
    return corrupt("{} declares byteLength {} but holds {} bytes", what, *declared, bytes.size());
  }
  return bytes.first(*declared);
}

// The bytes of bufferView `view`: decoded ones from out_, plain ones from their buffer.
Result<std::span<const std::uint8_t>> Rewriter::view_bytes(std::uint64_t view,
                                                           const std::string& who) {
  auto v = element("bufferViews", view, who);
  VOXDAG_RETURN_IF_ERROR(v);
  if (auto it = decoded_.find(view); it != decoded_.end())
    return std::span<const std::uint8_t>(out_).subspan(it->second.first, it->second.second);
  const std::string what = fmt::format("bufferView {}", view);
  auto buffer = get_uint(**v, "buffer", what);
  auto offset = get_uint(**v, "byteOffset", what, 0);
  auto length = get_uint(**v, "byteLength", what);
  if (!buffer || !offset || !length)
    return tl::unexpected(!buffer ? buffer.error() : !offset ? offset.error() : length.error());
  auto bytes = buffer_bytes(*buffer, what);
  VOXDAG_RETURN_IF_ERROR(bytes);
  if (*offset > bytes->size() || *length > bytes->size() - *offset) {
    return corrupt("{}: bytes [{}, {}+{}) lie past the end of buffer {} ({} bytes)", what, *offset,
                   *offset, *length, *buffer, bytes->size());
  }
  return bytes->subspan(*offset, *length);
}

Result<void> Rewriter::reserve(std::uint64_t bytes, const std::string& what) {
  if (bytes > max_bytes_ || out_.size() + 16 > max_bytes_ - bytes) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("{}: {} more bytes of decoded data exceed the limit of {}", what, bytes,
                            max_bytes_),
                file_);
  }
  return {};
}

// Appends n bytes (zeros when data is null) at a 16-byte aligned offset, returned.
std::size_t Rewriter::append(const std::uint8_t* data, std::size_t n) {
  out_.resize((out_.size() + 15) / 16 * 16);
  const std::size_t at = out_.size();
  if (data) {
    out_.insert(out_.end(), data, data + n);
  } else {
    out_.resize(at + n);
  }
  return at;
}

Result<void> Rewriter::decode_view(std::size_t v) {
  const std::string what = fmt::format("bufferView {}", v);
  const json& view = j_["bufferViews"][v];
  const json& ext = view["extensions"][kMeshopt];
  if (!ext.is_object()) return corrupt("{}: {} is not an object", what, kMeshopt);
  auto buffer = get_uint(ext, "buffer", what + " " + kMeshopt);
  auto offset = get_uint(ext, "byteOffset", what + " " + kMeshopt, 0);
  auto length = get_uint(ext, "byteLength", what + " " + kMeshopt);
  auto stride = get_uint(ext, "byteStride", what + " " + kMeshopt);
  auto count = get_uint(ext, "count", what + " " + kMeshopt);
  auto parent_length = get_uint(view, "byteLength", what);
  for (const auto* r : {&buffer, &offset, &length, &stride, &count, &parent_length})
    VOXDAG_RETURN_IF_ERROR(*r);
  const std::string mode = ext.value("mode", json()).is_string() ? ext["mode"].get<std::string>()
                                                                 : std::string("(missing)");
  const std::string filter = ext.contains("filter")
                                 ? (ext["filter"].is_string() ? ext["filter"].get<std::string>()
                                                              : std::string("(not a string)"))
                                 : std::string("NONE");
  const std::uint64_t s = *stride, n = *count;
  if (mode != "ATTRIBUTES" && mode != "TRIANGLES" && mode != "INDICES")
    return corrupt("{}: mode '{}' is not ATTRIBUTES, TRIANGLES or INDICES", what, mode);
  if (filter != "NONE" && filter != "OCTAHEDRAL" && filter != "QUATERNION" &&
      filter != "EXPONENTIAL") {
    return corrupt("{}: filter '{}' is not NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL", what,
                   filter);
  }
  if (n == 0) return corrupt("{}: count is 0", what);
  if (mode == "ATTRIBUTES" && (s == 0 || s % 4 != 0 || s > 256))
    return corrupt("{}: ATTRIBUTES byteStride {} is not a multiple of 4 in [4, 256]", what, s);
  if (mode != "ATTRIBUTES" && s != 2 && s != 4)
    return corrupt("{}: {} byteStride {} is not 2 or 4", what, mode, s);
  if (mode == "TRIANGLES" && n % 3 != 0)
    return corrupt("{}: TRIANGLES count {} is not a multiple of 3", what, n);
  if (mode != "ATTRIBUTES" && filter != "NONE")
    return corrupt("{}: filter {} with mode {}", what, filter, mode);
  if ((filter == "OCTAHEDRAL" && s != 4 && s != 8) || (filter == "QUATERNION" && s != 8))
    return corrupt("{}: filter {} with byteStride {}", what, filter, s);
  if (view.contains("byteStride") && view["byteStride"] != ext["byteStride"])
    return corrupt("{}: byteStride differs from its {} byteStride {}", what, kMeshopt, s);
  if (n > max_bytes_ / s) {  // s <= 256, so n * s cannot overflow past this check
    return fail(ErrorCode::kTooLarge,
                fmt::format("{}: count {} times byteStride {} exceeds the limit of {} bytes", what,
                            n, s, max_bytes_),
                file_);
  }
  const std::uint64_t size = n * s;
  if (*parent_length != size)
    return corrupt("{}: byteLength {} is not count {} times byteStride {}", what, *parent_length, n,
                   s);
  if (size / kMaxRatio > *length) {
    return corrupt("{}: {} compressed bytes cannot hold {} decoded bytes (truncated?)", what,
                   *length, size);
  }
  auto src = buffer_bytes(*buffer, what);
  VOXDAG_RETURN_IF_ERROR(src);
  if (*offset > src->size() || *length > src->size() - *offset) {
    return corrupt("{}: compressed bytes [{}, {}+{}) lie past the end of buffer {} ({} bytes)",
                   what, *offset, *offset, *length, *buffer, src->size());
  }
  if (auto r = reserve(size, what); !r) return r;
  const std::uint8_t* in = src->data() + *offset;
  const std::size_t at = append(nullptr, size);
  void* dst = out_.data() + at;
  int rc = 0;
  if (mode == "ATTRIBUTES") {
    rc = meshopt_decodeVertexBuffer(dst, n, s, in, *length);
  } else if (mode == "TRIANGLES") {
    rc = meshopt_decodeIndexBuffer(dst, n, s, in, *length);
  } else {
    rc = meshopt_decodeIndexSequence(dst, n, s, in, *length);
  }
  if (rc != 0) {
    // The header byte says the codec version; this libmeshoptimizer may predate the encoder's.
    const unsigned header = *length > 0 ? in[0] : 0, version = header & 15;
    const bool newer =
        (mode == "ATTRIBUTES" && (header >> 4) == 0xA && version > 0) ||
        (mode != "ATTRIBUTES" && (header >> 4) == (mode == "TRIANGLES" ? 0xE : 0xD) && version > 1);
    return corrupt("{}: {} data does not decode (meshoptimizer error {}{})", what, mode, rc,
                   newer
                       ? fmt::format(", codec version {} is newer than this library reads", version)
                       : std::string());
  }
  if (filter == "OCTAHEDRAL") meshopt_decodeFilterOct(dst, n, s);
  if (filter == "QUATERNION") meshopt_decodeFilterQuat(dst, n, s);
  if (filter == "EXPONENTIAL") meshopt_decodeFilterExp(dst, n, s);
  decoded_[v] = {at, size};
  in_out_.insert(v);
  return {};
}

Result<void> Rewriter::dequantize(std::size_t a) {
  json& acc = j_["accessors"][a];
  const std::string what = fmt::format("accessor {}", a);
  if (!acc.is_object()) return corrupt("{} is not an object", what);
  auto count = get_uint(acc, "count", what);
  auto ctype = get_uint(acc, "componentType", what);
  if (!count || !ctype) return tl::unexpected(!count ? count.error() : ctype.error());
  const int type = static_cast<int>(std::min<std::uint64_t>(*ctype, 1u << 20));
  if (type == kFloat) return {};
  const std::uint64_t csize = component_size(type);
  if (csize == 0) return corrupt("{}: componentType {} is not a glTF component type", what, type);
  static const std::map<std::string, std::uint64_t> kComponents = {
      {"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4}};
  const std::string t = acc.value("type", json()).is_string() ? acc["type"].get<std::string>() : "";
  const auto nc = kComponents.find(t);
  if (nc == kComponents.end())
    return corrupt("{}: type '{}' is not SCALAR or VEC2..VEC4 (a vertex attribute)", what, t);
  const json norm = acc.value("normalized", json(false));
  const bool normalized = norm.is_boolean() && norm.get<bool>();
  const std::uint64_t k = nc->second, n = *count;
  if (n > max_bytes_ / (4 * k)) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("{}: count {} exceeds the limit of {} bytes", what, n, max_bytes_),
                file_);
  }
  if (auto r = reserve(n * k * 4, what); !r) return r;
  std::vector<float> values(n * k, 0.0f);
  // Reads `n` elements at `offset` of bufferView `view` (stride: its byteStride or tight).
  auto read = [&](std::uint64_t view, std::uint64_t offset, std::uint64_t n_elems, int ctype_,
                  std::uint64_t k_, auto&& store) -> Result<void> {
    auto bytes = view_bytes(view, what);
    VOXDAG_RETURN_IF_ERROR(bytes);
    const std::uint64_t es = k_ * component_size(ctype_);
    auto s = get_uint(j_["bufferViews"][view], "byteStride", what, es);
    VOXDAG_RETURN_IF_ERROR(s);
    if (*s < es)
      return corrupt("{}: bufferView {} byteStride {} < element size {}", what, view, *s, es);
    if (n_elems > 0 && (offset > bytes->size() || es > bytes->size() - offset ||
                        (n_elems - 1) > (bytes->size() - offset - es) / *s)) {
      return corrupt(
          "{}: {} elements of {} bytes at byte {} lie past the end of bufferView {} ({} "
          "bytes)",
          what, n_elems, es, offset, view, bytes->size());
    }
    const std::uint64_t cs = component_size(ctype_);
    for (std::uint64_t i = 0; i < n_elems; ++i)
      for (std::uint64_t c = 0; c < k_; ++c) store(i, c, bytes->data() + offset + i * *s + c * cs);
    return {};
  };
  if (acc.contains("bufferView")) {
    auto view = get_uint(acc, "bufferView", what);
    auto offset = get_uint(acc, "byteOffset", what, 0);
    if (!view || !offset) return tl::unexpected(!view ? view.error() : offset.error());
    auto r = read(*view, *offset, n, type, k,
                  [&](std::uint64_t i, std::uint64_t c, const std::uint8_t* p) {
                    values[i * k + c] = read_component(p, type, normalized);
                  });
    if (!r) return r;
  }
  if (acc.contains("sparse")) {
    const json& sp = acc["sparse"];
    const std::string sw = what + " sparse";
    if (!sp.is_object() || !sp.value("indices", json()).is_object() ||
        !sp.value("values", json()).is_object()) {
      return corrupt("{} lacks indices or values", sw);
    }
    auto sn = get_uint(sp, "count", sw);
    auto iv = get_uint(sp["indices"], "bufferView", sw + " indices");
    auto io = get_uint(sp["indices"], "byteOffset", sw + " indices", 0);
    auto it = get_uint(sp["indices"], "componentType", sw + " indices");
    auto vv = get_uint(sp["values"], "bufferView", sw + " values");
    auto vo = get_uint(sp["values"], "byteOffset", sw + " values", 0);
    for (const auto* r : {&sn, &iv, &io, &it, &vv, &vo}) VOXDAG_RETURN_IF_ERROR(*r);
    if (*it != 5121 && *it != 5123 && *it != 5125)
      return corrupt("{} indices: componentType {} is not an unsigned integer type", sw, *it);
    if (*sn > n) return corrupt("{}: count {} exceeds the accessor's {}", sw, *sn, n);
    std::vector<std::uint64_t> index(*sn);
    auto r = read(*iv, *io, *sn, static_cast<int>(*it), 1,
                  [&](std::uint64_t i, std::uint64_t, const std::uint8_t* p) {
                    index[i] = *it == 5121   ? p[0]
                               : *it == 5123 ? (p[0] | p[1] << 8)
                                             : bytes::load_le<std::uint32_t>(p);
                  });
    if (!r) return r;
    for (std::uint64_t i = 0; i < *sn; ++i)
      if (index[i] >= n)
        return corrupt("{}: index {} is out of range ({} elements)", sw, index[i], n);
    // glTF requires values tightly packed (no byteStride), like the indices.
    r = read(*vv, *vo, *sn, type, k, [&](std::uint64_t i, std::uint64_t c, const std::uint8_t* p) {
      values[index[i] * k + c] = read_component(p, type, normalized);
    });
    if (!r) return r;
  }
  const std::size_t at =
      append(reinterpret_cast<const std::uint8_t*>(values.data()), values.size() * sizeof(float));
  const std::size_t new_view = j_["bufferViews"].size();
  j_["bufferViews"].push_back(
      json{{"buffer", 0}, {"byteOffset", at}, {"byteLength", values.size() * sizeof(float)}});
  in_out_.insert(new_view);
  acc["bufferView"] = new_view;
  acc.erase("byteOffset");
  acc.erase("sparse");
  acc.erase("normalized");
  acc["componentType"] = kFloat;
  for (const char* key : {"min", "max"}) {
    if (!acc.contains(key)) continue;
    json& m = acc[key];
    bool ok = m.is_array();
    for (std::size_t i = 0; ok && i < m.size(); ++i) {
      json& x = m[i];
      if (!x.is_number()) {
        ok = false;
        break;
      }
      const double d = x.get<double>();
      x = normalized
              ? std::max(d / ((1ull << (8 * csize - (type == 5120 || type == 5122))) - 1), -1.0)
              : d;
    }
    if (!ok) acc.erase(key);
  }
  return {};
}

// Buffer 0 becomes out_; the input's buffers that plain views still use follow, in order.
Result<void> Rewriter::renumber_buffers() {
  json& views = j_["bufferViews"];
  const std::size_t old_count = j_["buffers"].is_array() ? j_["buffers"].size() : 0;
  std::map<std::uint64_t, std::uint64_t> renumber;
  json buffers = json::array({json{{"byteLength", 0}}});
  for (std::size_t v = 0; v < views.size(); ++v) {
    if (in_out_.count(v)) continue;
    const std::string what = fmt::format("bufferView {}", v);
    if (!views[v].is_object()) return corrupt("{} is not an object", what);
    auto b = get_uint(views[v], "buffer", what);
    VOXDAG_RETURN_IF_ERROR(b);
    if (*b >= old_count)
      return corrupt("{} refers to buffers {}, which does not exist ({} of them)", what, *b,
                     old_count);
    if (glb_body(*b)) continue;  // stays at the start of out_
    const json& buf = j_["buffers"][*b];
    if (!buf.is_object() || !buf.contains("uri")) {
      return corrupt("{} reads buffer {}, which has no uri (a fallback placeholder holds no data)",
                     what, *b);
    }
    if (!renumber.count(*b)) {
      renumber[*b] = buffers.size();
      json kept = buf;
      if (kept.contains("extensions") && kept["extensions"].is_object()) {
        kept["extensions"].erase(kMeshopt);
        if (kept["extensions"].empty()) kept.erase("extensions");
      }
      buffers.push_back(std::move(kept));
    }
  }
  for (std::size_t v = 0; v < views.size(); ++v) {
    json& view = views[v];
    if (auto d = decoded_.find(v); d != decoded_.end()) {
      view["buffer"] = 0;
      view["byteOffset"] = d->second.first;
      view["byteLength"] = d->second.second;
      view["extensions"].erase(kMeshopt);
      if (view["extensions"].empty()) view.erase("extensions");
    } else if (!in_out_.count(v)) {
      const std::uint64_t b = view["buffer"].get<std::uint64_t>();
      view["buffer"] = glb_body(b) ? 0 : renumber.at(b);
    }
  }
  if (out_.empty()) out_.resize(4);
  buffers[0]["byteLength"] = out_.size();
  j_["buffers"] = std::move(buffers);
  return {};
}

void Rewriter::drop_extension_names() {
  for (const char* key : {"extensionsUsed", "extensionsRequired"}) {
    if (!j_.contains(key) || !j_[key].is_array()) continue;
    json kept = json::array();
    for (const json& e : j_[key])
      if (e != kMeshopt && e != kQuantization) kept.push_back(e);
    if (kept.empty()) {
      j_.erase(key);
    } else {
      j_[key] = std::move(kept);
    }
  }
}

Bytes Rewriter::glb() const {
  std::string text = j_.dump(-1, ' ', false, json::error_handler_t::replace);
  text.resize((text.size() + 3) / 4 * 4, ' ');
  const std::size_t bin = (out_.size() + 3) / 4 * 4;
  Bytes g;
  g.reserve(28 + text.size() + bin);
  bytes::append_le<std::uint32_t>(g, kGlbMagic);
  bytes::append_le<std::uint32_t>(g, 2);
  bytes::append_le<std::uint32_t>(g, static_cast<std::uint32_t>(28 + text.size() + bin));
  bytes::append_le<std::uint32_t>(g, static_cast<std::uint32_t>(text.size()));
  bytes::append_le<std::uint32_t>(g, kChunkJson);
  g.insert(g.end(), text.begin(), text.end());
  bytes::append_le<std::uint32_t>(g, static_cast<std::uint32_t>(bin));
  bytes::append_le<std::uint32_t>(g, kChunkBin);
  g.insert(g.end(), out_.begin(), out_.end());
  g.resize(28 + text.size() + bin, 0);
  return g;
}

Result<std::optional<Bytes>> Rewriter::run() {
  if (!j_.is_object()) return corrupt("glTF JSON is not an object");
  for (const char* key : {"buffers", "bufferViews", "accessors", "meshes"})
    if (j_.contains(key) && !j_[key].is_array()) return corrupt("glTF {} is not an array", key);
  const json no_array = json::array();
  const json& views =
      j_.contains("bufferViews") && j_["bufferViews"].is_array() ? j_["bufferViews"] : no_array;
  std::vector<std::size_t> compressed;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const json& view = views[v];
    if (!view.is_object()) continue;
    const auto e = view.find("extensions");
    if (e != view.end() && e->is_object() && e->contains(kMeshopt)) {
      compressed.push_back(v);
    } else if (view.value("buffer", json()) == 0) {
      keep_bin_ = true;  // a plain view of buffer 0
    }
  }
  // Attribute accessors of every primitive and morph target (JOINTS_n stay integers).
  std::set<std::size_t> attributes;
  const json& accessors =
      j_.contains("accessors") && j_["accessors"].is_array() ? j_["accessors"] : no_array;
  auto collect = [&](const json& attrs) {
    if (!attrs.is_object()) return;
    for (const auto& [name, index] : attrs.items()) {
      if (name.rfind("JOINTS_", 0) == 0 || !index.is_number_unsigned()) continue;
      const std::uint64_t a = index.get<std::uint64_t>();
      if (a < accessors.size() && accessors[a].is_object() &&
          accessors[a].value("componentType", json(kFloat)) != kFloat)
        attributes.insert(a);
    }
  };
  if (j_.contains("meshes") && j_["meshes"].is_array()) {
    for (const json& mesh : j_["meshes"]) {
      if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array())
        continue;
      for (const json& prim : mesh["primitives"]) {
        if (!prim.is_object()) continue;
        collect(prim.value("attributes", json()));
        if (prim.contains("targets") && prim["targets"].is_array())
          for (const json& t : prim["targets"]) collect(t);
      }
    }
  }
  if (compressed.empty() && attributes.empty()) return std::optional<Bytes>();
  if (keep_bin_ && glb_body(0)) append(glb_bin_->data(), glb_bin_->size());
  for (std::size_t v : compressed) VOXDAG_RETURN_IF_ERROR(decode_view(v));
  for (std::size_t a : attributes) VOXDAG_RETURN_IF_ERROR(dequantize(a));
  VOXDAG_RETURN_IF_ERROR(renumber_buffers());
  drop_extension_names();
  return std::optional<Bytes>(glb());
}

}  // namespace

std::string uri_decode(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      out.push_back(static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16)));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

bool gltf_mentions_extensions(const fs::path& path, std::uint64_t max_bytes) {
  std::string text;
  std::ifstream in(path, std::ios::binary);
  std::uint8_t head[20] = {};
  if (!in || !in.read(reinterpret_cast<char*>(head), sizeof head) ||
      bytes::load_le<std::uint32_t>(head) != kGlbMagic) {
    auto bytes = read_file_bytes(path, max_bytes);
    if (!bytes) return false;
    text.assign(bytes->begin(), bytes->end());
  } else {
    if (bytes::load_le<std::uint32_t>(head + 16) != kChunkJson ||
        bytes::load_le<std::uint32_t>(head + 12) > max_bytes)
      return false;
    text.resize(bytes::load_le<std::uint32_t>(head + 12));
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<std::size_t>(in.gcount()));
  }
  return text.find(kMeshopt) != std::string::npos || text.find(kQuantization) != std::string::npos;
}

Result<std::optional<Bytes>> rewrite_gltf(std::span<const std::uint8_t> file,
                                          const std::filesystem::path& path,
                                          std::uint64_t max_bytes) {
  const std::string name = path.string();
  auto c = split(file, name);
  VOXDAG_RETURN_IF_ERROR(c);
  json j = json::parse(c->json.begin(), c->json.end(), nullptr, false);
  if (j.is_discarded()) return fail(ErrorCode::kCorrupt, "glTF JSON does not parse", name);
  try {
    return Rewriter(std::move(j), c->bin, path, max_bytes).run();
  } catch (const json::exception& e) {  // a JSON shape the checks above missed: still an error
    return fail(ErrorCode::kCorrupt, fmt::format("glTF JSON: {}", e.what()), name);
  }
}

}  // namespace voxdag::detail
