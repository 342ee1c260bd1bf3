#!/usr/bin/env python3
"""Writes the importer rejection corpus into reject/ next to this script, with expected.json.

Each file is a small broken input; expected.json maps its name to the ErrorCode name, a substring
of the message and the byte offset the error must name (null where no offset applies). Run it
again after changing a case and commit the output: tests/import/reject_test.cpp reads it.
"""
import json
import os
import struct

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "reject")
cases = {}


def emit(name, data, code, message, offset):
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)
    cases[name] = {"code": code, "message": message, "offset": offset}


# --- .vox -------------------------------------------------------------------------------------
def i32(v):
    return struct.pack("<i", v)


def chunk(cid, content=b"", children=b""):
    return cid + i32(len(content)) + i32(len(children)) + content + children


def vstr(s):
    return i32(len(s)) + s


def vdict(pairs):
    return i32(len(pairs)) + b"".join(vstr(k) + vstr(v) for k, v in pairs)


def size(x, y, z):
    return chunk(b"SIZE", i32(x) + i32(y) + i32(z))


def xyzi(voxels):
    return chunk(b"XYZI", i32(len(voxels)) + b"".join(bytes(v) for v in voxels))


def ntrn(nid, child, frame=(), layer=0):
    return chunk(b"nTRN", i32(nid) + vdict([]) + i32(child) + i32(-1) + i32(layer) + i32(1)
                 + vdict(list(frame)))


def ngrp(nid, children):
    return chunk(b"nGRP", i32(nid) + vdict([]) + i32(len(children))
                 + b"".join(i32(c) for c in children))


def nshp(nid, model):
    return chunk(b"nSHP", i32(nid) + vdict([]) + i32(1) + i32(model) + vdict([]))


def vox(children, version=150, magic=b"VOX "):
    return magic + i32(version) + chunk(b"MAIN", b"", children)


MODEL = size(2, 2, 2) + xyzi([(0, 0, 0, 1), (1, 1, 1, 2)])
FIRST = 20  # offset of the first child of MAIN
AFTER_MODEL = FIRST + len(MODEL)

emit("vox_bad_magic.vox", vox(MODEL, magic=b"VOXX"), "bad-magic", "missing 'VOX ' magic", 0)
emit("vox_empty.vox", b"", "bad-magic", "missing 'VOX ' magic", 0)
emit("vox_version.vox", vox(MODEL, version=300), "unsupported", "version 300", 4)
whole = vox(MODEL)
emit("vox_main_past_eof.vox", whole[:-5], "truncated", "past the end of the file", 8)
# An XYZI whose content size runs past MAIN's children (the file is cut to MAIN's end).
bad_xyzi = size(2, 2, 2) + b"XYZI" + i32(400) + i32(0) + i32(1) + bytes((0, 0, 0, 1))
emit("vox_truncated_chunk.vox", vox(bad_xyzi), "truncated", "past the end of its parent",
     FIRST + 24)
emit("vox_chunk_header_cut.vox", vox(MODEL + b"RGB"), "truncated", "chunk header",
     AFTER_MODEL)
emit("vox_palette_index0.vox", vox(size(2, 2, 2) + xyzi([(0, 0, 0, 1), (1, 0, 0, 0)])),
     "corrupt", "palette index 0", FIRST + 24 + 16 + 4)
emit("vox_model_too_large.vox", vox(size(257, 1, 1) + xyzi([])), "too-large", "exceeds 256",
     FIRST)
emit("vox_zero_size.vox", vox(size(4, 0, 4) + xyzi([])), "corrupt", "zero or negative side",
     FIRST)
emit("vox_xyzi_count.vox",
     vox(size(2, 2, 2) + chunk(b"XYZI", i32(1000) + bytes((0, 0, 0, 1)))), "corrupt",
     "XYZI declares 1000 voxels", FIRST + 24)
emit("vox_voxel_outside.vox", vox(size(2, 2, 2) + xyzi([(0, 0, 0, 1), (0, 2, 0, 1)])),
     "corrupt", "outside its model size", FIRST + 24 + 16 + 4)
emit("vox_xyzi_without_size.vox", vox(xyzi([(0, 0, 0, 1)])), "corrupt",
     "XYZI chunk without a preceding SIZE", FIRST)
emit("vox_size_without_xyzi.vox", vox(MODEL + size(1, 1, 1)), "corrupt",
     "SIZE chunk without a following XYZI", AFTER_MODEL)
emit("vox_unknown_node.vox", vox(MODEL + ntrn(0, 1) + ngrp(1, [2, 9]) + ntrn(2, 3) + nshp(3, 0)),
     "corrupt", "unknown node id 9", AFTER_MODEL + len(ntrn(0, 1)))
emit("vox_unknown_model.vox", vox(MODEL + ntrn(0, 1) + nshp(1, 4)), "corrupt",
     "unknown model id 4", AFTER_MODEL + len(ntrn(0, 1)))
emit("vox_cycle.vox", vox(MODEL + ntrn(0, 1) + ngrp(1, [2]) + ntrn(2, 1)), "corrupt",
     "cycle through node 1", AFTER_MODEL + len(ntrn(0, 1)))
deep = b"".join(ntrn(i, i + 1) for i in range(80)) + nshp(80, 0)
emit("vox_deep.vox", vox(MODEL + deep), "corrupt", "deeper than 64",
     AFTER_MODEL + 64 * len(ntrn(0, 1)))
wide = (ntrn(0, 1) + ngrp(1, [2, 4]) + ntrn(2, 3, [(b"_t", b"-700000 0 0")]) + nshp(3, 0)
        + ntrn(4, 5, [(b"_t", b"700000 0 0")]) + nshp(5, 0))
emit("vox_extent.vox", vox(MODEL + wide), "too-large", "exceeds the largest grid", None)
emit("vox_bad_rotation.vox", vox(MODEL + ntrn(0, 1, [(b"_r", b"15")]) + nshp(1, 0)), "corrupt",
     "invalid rotation '15'", AFTER_MODEL + 12 + 4 + 4 + 16 + 4)
emit("vox_string_overflow.vox",
     vox(MODEL + chunk(b"nSHP", i32(0) + i32(1) + i32(1000) + b"_name")), "corrupt",
     "runs past the end of its chunk", AFTER_MODEL + 12 + 8)

# --- PLY --------------------------------------------------------------------------------------
def ply_header(fmt, elements):
    lines = ["ply", "format %s 1.0" % fmt]
    for name, count, props in elements:
        lines.append("element %s %d" % (name, count))
        lines += ["property " + p for p in props]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode()


XYZ = ["float x", "float y", "float z"]
emit("ply_bad_magic.ply", b"PLY\nformat ascii 1.0\nend_header\n", "bad-magic", "missing 'ply'", 0)
emit("ply_format.ply", b"ply\nformat binary_pdp_endian 1.0\nend_header\n", "unsupported",
     "binary_pdp_endian", 4)
emit("ply_no_end_header.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
     "truncated", "end_header", 55)
h = ply_header("binary_little_endian", [("face", 100, ["int a", "int b"]), ("vertex", 1, XYZ)])
emit("ply_count_past_end.ply", h + b"\0" * 40, "truncated", "past the end of the file",
     h.index(b"element face"))
h = ply_header("binary_little_endian", [("vertex", 10**12, XYZ + ["uchar red"])])
emit("ply_vertex_count_huge.ply", h + b"\0" * 26, "too-large", "vertex count 1000000000000",
     h.index(b"element vertex"))
h = ply_header("ascii", [("vertex", 2, XYZ)])
emit("ply_nan.ply", h + b"0 0 0\n1 NaN 2\n", "corrupt", "non-finite y", len(h) + 6)
h = ply_header("binary_big_endian", [("vertex", 2, XYZ)])
emit("ply_inf_binary.ply", h + struct.pack(">6f", 0, 0, 0, 1, 2, float("inf")), "corrupt",
     "non-finite z", len(h) + 12)
h = ply_header("ascii", [("vertex", 2, XYZ)])
emit("ply_malformed_number.ply", h + b"0 0 0\n1 2 3e\n", "corrupt", "malformed number '3e'",
     len(h) + 10)
h = ply_header("ascii", [("vertex", 1, ["float x", "float y", "uchar red"])])
emit("ply_missing_z.ply", h + b"0 0 0\n", "corrupt", "no scalar property 'z'",
     h.index(b"element vertex"))
h = ply_header("ascii", [("vertex", 3, XYZ)])
emit("ply_truncated_ascii.ply", h + b"0 0 0\n1 1 1\n22 22", "truncated",
     "element 'vertex' item 2", len(h) + 17)
h = ply_header("binary_little_endian", [("vertex", 1, XYZ + ["list uchar int idx"])])
emit("ply_list_past_end.ply", h + struct.pack("<3fB", 0, 0, 0, 200) + b"\0" * 8, "truncated",
     "file ends inside the data", len(h) + 13)
emit("ply_unknown_type.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\n"
     b"end_header\n0\n", "corrupt", "unknown property type 'float128'", 38)
h = ply_header("ascii", [("vertex", 1, ["uchar x", "uchar y", "uchar z"])])
emit("ply_value_range.ply", h + b"1 2 300\n", "corrupt", "out of range", len(h) + 4)

# --- binvox -----------------------------------------------------------------------------------
BV = b"#binvox 1\ndim 2 2 2\ntranslate 0 0 0\nscale 1\ndata\n"
emit("binvox_bad_magic.binvox", b"#voxbin 1\n" + BV[10:] + bytes((1, 8)), "bad-magic",
     "missing '#binvox'", 0)
emit("binvox_rle_sum_short.binvox", BV + bytes((1, 3, 0, 4)), "truncated",
     "data ends after 7 of 8 voxels", len(BV) + 4)
emit("binvox_rle_sum_long.binvox", BV + bytes((1, 3, 0, 6)), "corrupt",
     "sum past the 8 voxels", len(BV) + 2)
emit("binvox_trailing_runs.binvox", BV + bytes((1, 8, 0, 1)), "corrupt", "sum past the 8 voxels",
     len(BV) + 2)
emit("binvox_zero_run.binvox", BV + bytes((1, 0, 1, 8)), "corrupt", "zero run length",
     len(BV) + 1)
emit("binvox_bad_value.binvox", BV + bytes((3, 8)), "corrupt", "run value 3 is not 0 or 1",
     len(BV))
emit("binvox_odd_byte.binvox", BV + bytes((1, 7, 1)), "truncated",
     "data ends after 7 of 8 voxels", len(BV) + 2)
emit("binvox_unequal_dims.binvox", b"#binvox 1\ndim 2 4 2\ndata\n" + bytes((1, 16)),
     "unsupported", "dims 2 4 2 are not equal", 10)
emit("binvox_dim_too_large.binvox", b"#binvox 1\ndim 1048577 1048577 1048577\ndata\n",
     "too-large", "exceeds the largest grid", 10)
emit("binvox_no_data.binvox", b"#binvox 1\ndim 2 2 2\n", "truncated", "no 'data' line", 20)
emit("binvox_no_dim.binvox", b"#binvox 1\nscale 1\ndata\n" + bytes((1, 8)), "corrupt",
     "no dim line", 0)

# --- dispatch ---------------------------------------------------------------------------------
emit("unknown_extension.xyz", b"x", "unsupported", "unsupported extension '.xyz'", None)

with open(os.path.join(HERE, "expected.json"), "w") as f:
    json.dump(cases, f, indent=2, sort_keys=True)
    f.write("\n")
print("wrote %d cases to %s" % (len(cases), HERE))
