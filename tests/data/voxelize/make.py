#!/usr/bin/env python3
"""Regenerates the tiny hand-made meshes of the voxelizer tests (run from this folder)."""
import base64, json, math, struct, zlib

def png(path, w, h, pixel):
    rows = b''.join(b'\0' + b''.join(bytes(pixel(x, y)) for x in range(w)) for y in range(h))
    def chunk(t, d):
        c = struct.pack('>I', len(d)) + t + d
        return c + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
    data = (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 6, 0, 0, 0))
            + chunk(b'IDAT', zlib.compress(rows, 9)) + chunk(b'IEND', b''))
    open(path, 'wb').write(data)

# 64x64 checker of 16-texel blocks: red where (bx + by) is even, blue elsewhere.
png('checker.png', 64, 64,
    lambda x, y: (255, 0, 0, 255) if ((x // 16) + (y // 16)) % 2 == 0 else (0, 0, 255, 255))
# Cut-outs (alphaMode MASK): 64x64, the left half opaque red, the right half transparent blue
# (the color a transparent texel holds must not show).
png('cutout.png', 64, 64, lambda x, y: (255, 0, 0, 255) if x < 32 else (0, 0, 255, 0))
# 64x64 alpha checker of single texels (opaque green, transparent black): half covered at any
# level coarser than the texels.
png('alpha_checker.png', 64, 64,
    lambda x, y: (0, 255, 0, 255) if (x + y) % 2 == 0 else (0, 0, 0, 0))
# 8x8: the left half green, the right half yellow (for KHR_texture_transform).
png('halves.png', 8, 8, lambda x, y: (0, 255, 0, 255) if x < 4 else (255, 255, 0, 255))

def gltf(name, pos, uv, idx, image=None, transform=None, bin_name=None, bin_cut=0,
         extra_index=None, factor=(1, 1, 1, 1), alpha_mode=None, alpha_cutoff=None):
    vb = struct.pack('%df' % len(pos), *pos)
    ub = struct.pack('%df' % len(uv), *uv)
    ib = struct.pack('%dH' % len(idx), *idx)
    while len(ib) % 4: ib += b'\0'
    blob = vb + ub + ib
    buf = {"byteLength": len(blob)}
    if bin_name:
        buf["uri"] = bin_name
        if bin_cut >= 0:
            open(bin_name, 'wb').write(blob[:len(blob) - bin_cut])
    else:
        buf["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    n = len(pos) // 3
    g = {"asset": {"version": "2.0", "generator": "voxdag tests/data/voxelize/make.py"},
         "buffers": [buf],
         "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(vb)},
                         {"buffer": 0, "byteOffset": len(vb), "byteLength": len(ub)},
                         {"buffer": 0, "byteOffset": len(vb) + len(ub), "byteLength": 2 * len(idx)}],
         "accessors": [{"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
                        "min": [min(p for p in pos[i::3] if p == p) for i in range(3)],
                        "max": [max(p for p in pos[i::3] if p == p) for i in range(3)]},
                       {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC2"},
                       {"bufferView": 2, "componentType": 5123, "count": len(idx), "type": "SCALAR"}],
         "materials": [{"pbrMetallicRoughness": {"baseColorFactor": list(factor)}}],
         "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2,
                                     "material": 0}]}],
         "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    if alpha_mode:
        g["materials"][0]["alphaMode"] = alpha_mode
    if alpha_cutoff is not None:
        g["materials"][0]["alphaCutoff"] = alpha_cutoff
    if image:
        g["images"] = [{"uri": image}]
        g["samplers"] = [{"wrapS": 33071, "wrapT": 33071}]
        g["textures"] = [{"source": 0, "sampler": 0}]
        info = {"index": 0}
        if transform:
            g["extensionsUsed"] = ["KHR_texture_transform"]
            info["extensions"] = {"KHR_texture_transform": transform}
        g["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = info
    open(name, 'w').write(json.dumps(g, indent=1))

quad = [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0]
quad_uv = [0, 1, 1, 1, 1, 0, 0, 0]  # glTF v points down: the image's top row at y = 1
quad_idx = [0, 1, 2, 0, 2, 3]
gltf('checker_quad.gltf', quad, quad_uv, quad_idx, image='checker.png')
# Offset 0.5 in u with scale 0.5: the quad shows only the right (yellow) half of halves.png.
gltf('transform_quad.gltf', quad, quad_uv, quad_idx, image='halves.png',
     transform={"offset": [0.5, 0], "scale": [0.5, 1], "rotation": 0})
# Rotation by 90 degrees then offset (0, 1): u' = v, v' = 1 - u. With quad_uv the quad's
# u' = 1 - y, so the left half of the image (green) maps onto y > 0.5.
gltf('rotate_quad.gltf', quad, quad_uv, quad_idx, image='halves.png',
     transform={"offset": [0, 1], "rotation": math.pi / 2})
gltf('missing_texture.gltf', quad, quad_uv, quad_idx, image='no such file.png',
     factor=(0.5, 0.5, 0.5, 1))
gltf('external_bin.gltf', quad, quad_uv, quad_idx, bin_name='external_bin.bin')
gltf('missing_bin.gltf', quad, quad_uv, quad_idx, bin_name='missing_bin.bin', bin_cut=-1)
gltf('truncated_bin.gltf', quad, quad_uv, quad_idx, bin_name='truncated_bin.bin', bin_cut=20)
gltf('nan_vertex.gltf', [0, 0, 0, 1, float('nan'), 0, 1, 1, 0, 0, 1, 0], quad_uv, quad_idx)
gltf('index_out_of_range.gltf', quad, quad_uv, [0, 1, 2, 0, 2, 9])
# The cut-out quad: MASK with the default cutoff (0.5), and the half-covered checker with
# cutoffs 0.4 (kept) and 0.6 (dropped); a BLEND quad of alpha 0.3 (kept from --blend-cutoff 0.3).
gltf('cutout_quad.gltf', quad, quad_uv, quad_idx, image='cutout.png', alpha_mode='MASK')
gltf('alpha_checker_04.gltf', quad, quad_uv, quad_idx, image='alpha_checker.png',
     alpha_mode='MASK', alpha_cutoff=0.4)
gltf('alpha_checker_06.gltf', quad, quad_uv, quad_idx, image='alpha_checker.png',
     alpha_mode='MASK', alpha_cutoff=0.6)
gltf('blend_quad.gltf', quad, quad_uv, quad_idx, alpha_mode='BLEND', factor=(1, 1, 1, 0.3))
