// Internal: EXT_meshopt_compression and KHR_mesh_quantization for the mesh loader.
//
// assimp 5.2 reads neither extension: a compressed bufferView's own buffer is a placeholder with
// no data, and quantized (integer) vertex attributes are copied into floats bit for bit. The
// loader therefore hands such a file to assimp as an equivalent plain glTF made here, in memory:
// the compressed views decoded with libmeshoptimizer, the quantized attributes converted to float.
// Files that use neither extension are not touched (gltf_mentions_extensions() reads only their
// JSON and does not parse it).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "voxdag/error.hpp"

namespace voxdag::detail {

// True when the glTF JSON of `path` (the whole .gltf, or a .glb's JSON chunk: its 20-byte header
// and that chunk are all that is read) contains the text "EXT_meshopt_compression" or
// "KHR_mesh_quantization". A plain substring search, no parse: false positives only cost a
// rewrite_gltf() that returns nullopt. False when the file cannot be read or its JSON is larger
// than `max_bytes` (the loader's normal path then reports the problem). Reentrant.
bool gltf_mentions_extensions(const std::filesystem::path& path, std::uint64_t max_bytes);

// Rewrites the glTF 2.0 asset `file` (the bytes of a .gltf or .glb; `path` names it in messages,
// and relative buffer URIs resolve against its folder) as an equivalent GLB without the two
// extensions. Returns nullopt when there is nothing to rewrite: no bufferView carries an
// EXT_meshopt_compression object and every mesh attribute (JOINTS_n aside) is float. Otherwise
// the GLB holds the input's JSON with
//  - each compressed bufferView decoded (mode ATTRIBUTES, TRIANGLES or INDICES; filter NONE,
//    OCTAHEDRAL, QUATERNION or EXPONENTIAL, per the extension's spec) into the binary chunk,
//  - each quantized attribute accessor (byte/short, normalized or not, sparse or not; POSITION,
//    NORMAL, TEXCOORD_n, COLOR_n, morph targets) converted to float in a new bufferView there,
//  - buffer 0 the binary chunk (which starts with the input's own binary chunk when plain views
//    still use it), the buffers nothing references any more (fallback placeholders, compressed
//    data) dropped, the others renumbered with their URIs unchanged,
//  - both extension names removed from extensionsUsed and extensionsRequired.
// Every offset, length, stride and count is checked against its buffer before anything is read,
// and the decoder's preconditions (stride, count % 3) before it is called. Errors, all naming
// `path` and the bufferView or accessor concerned: kCorrupt for a bad GLB container, JSON,
// index, range, mode, filter or stride, or a bitstream the decoder refuses; kTooLarge when the
// decoded and converted data would exceed `max_bytes`; kIo (naming the buffer file) when a
// referenced .bin cannot be read; kUnsupported for compressed or quantized data in a data: URI.
// Cost: one JSON parse and dump, each referenced buffer read once, O(decoded bytes). Allocates
// the output, the JSON tree and the external buffers read. Reentrant.
Result<std::optional<std::vector<std::uint8_t>>> rewrite_gltf(std::span<const std::uint8_t> file,
                                                              const std::filesystem::path& path,
                                                              std::uint64_t max_bytes);

// Decodes the %XX escapes of a URI path; returns the input unchanged where an escape is bad.
std::string uri_decode(const std::string& s);

}  // namespace voxdag::detail
