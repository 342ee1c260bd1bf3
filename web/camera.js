// Camera math shared with `voxdag render` (src/render/camera.cpp, include/voxdag/camera.hpp): the pinhole frame, the
// automatic views, and the URL hash format "camera=ex,ey,ez,tx,ty,tz,ux,uy,uz&fov=50", which is
// `voxdag render --camera ... --fov ...` verbatim.

export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [
  a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
export const length = (a) => Math.sqrt(dot(a, a));
export const normalize = (a) => { const n = length(a); return n > 0 ? scale(a, 1 / n) : a; };

// A direction given for z up, rotated so that z goes to `up` (0 x, 1 y, 2 z).
export function fromZUp(v, up) {
  if (up === 1) return [v[0], v[2], -v[1]];
  if (up === 0) return [v[2], v[0], v[1]];
  return v;
}

export const kLightDir = [0.3, -0.5, 0.8];
export const kAmbient = 0.3;

// fit_camera(): the view from "front", "iso" or "top" nearest to the scene holding every corner
// of the occupied cells (scene.json "cells": {size, lo: [x0, y0, z0, x1, ...]}; none: the whole
// grid), shifted sideways to center them; the eye backs off 5 % (see camera.hpp).
export function fitCamera(cells, resolution, view, fov, aspect, up) {
  let size = resolution, lo = [0, 0, 0];
  if (cells && cells.lo.length > 0) { size = cells.size; lo = cells.lo; }
  let dir = [0, -1, 0], camUp = [0, 0, 1];
  if (view === 'iso') dir = normalize([1, -1, 1]);
  else if (view === 'top') { dir = [0, 0, 1]; camUp = [0, 1, 0]; }
  dir = fromZUp(dir, up);
  camUp = fromZUp(camUp, up);
  const r = normalize(cross(scale(dir, -1), camUp));
  const u = cross(r, scale(dir, -1));
  const tanV = Math.tan(0.5 * fov * Math.PI / 180);
  const tanH = tanV * Math.max(aspect, 1e-6);
  const half = 0.5 * resolution, center = [half, half, half];
  let xHi = -Infinity, xLo = Infinity, yHi = -Infinity, yLo = Infinity;
  for (let c = 0; c < lo.length; c += 3) {
    for (let k = 0; k < 8; ++k) {
      const off = sub([lo[c] + (k & 1 ? size : 0), lo[c + 1] + (k & 2 ? size : 0),
        lo[c + 2] + (k & 4 ? size : 0)], center);
      const x = dot(off, r), y = dot(off, u), z = dot(off, dir);
      xHi = Math.max(xHi, x + tanH * z); xLo = Math.min(xLo, x - tanH * z);
      yHi = Math.max(yHi, y + tanV * z); yLo = Math.min(yLo, y - tanV * z);
    }
  }
  const a = 0.5 * (xHi + xLo), b = 0.5 * (yHi + yLo);
  const s = Math.max(0.5 * (xHi - xLo) / tanH, 0.5 * (yHi - yLo) / tanV);
  const target = add(center, add(scale(r, a), scale(u, b)));
  return { eye: add(target, scale(dir, Math.max(1, 1.05 * s))), target, up: camUp, fov };
}

// camera_frame(): forward, right and up of the image plane.
export function cameraFrame(c) {
  const fwd = normalize(sub(c.target, c.eye));
  const right = normalize(cross(fwd, c.up));
  return { eye: c.eye, fwd, right, up: cross(right, fwd), tanHalf: Math.tan(0.5 * c.fov * Math.PI / 180) };
}

// validate_camera(): null when usable, else the problem.
export function cameraProblem(c) {
  const all = [...c.eye, ...c.target, ...c.up, c.fov];
  if (!all.every(Number.isFinite)) return 'non-finite value';
  if (!(c.fov > 0 && c.fov < 180)) return `fov ${c.fov} outside (0, 180)`;
  const f = sub(c.target, c.eye);
  if (!(length(f) > 0)) return 'eye and target coincide';
  if (!(length(c.up) > 0)) return 'up vector is zero';
  if (!(length(cross(f, c.up)) > 1e-9 * length(f) * length(c.up))) return 'up is parallel to the view';
  return null;
}

const fmt3 = (v) => v.map((x) => x.toFixed(3)).join(',');

// The hash / `voxdag render` form of a camera: "ex,ey,ez,tx,ty,tz,ux,uy,uz" and the fov.
export function cameraArg(c) { return `${fmt3(c.eye)},${fmt3(c.target)},${fmt3(c.up)}`; }

// Parses location.hash: camera, fov, view (front|iso|top), lod (pixels), res (resolution
// scale), ui (0 hides the overlay), mode (orbit|fly). Unknown keys are ignored.
export function parseHash(hash) {
  const out = {};
  for (const part of hash.replace(/^#/, '').split('&')) {
    if (!part) continue;
    const [k, v = ''] = part.split('=');
    out[decodeURIComponent(k)] = decodeURIComponent(v);
  }
  const r = { camera: null, fov: 50, view: out.view || 'iso', ui: out.ui !== '0', mode: out.mode || 'orbit' };
  if (out.fov !== undefined && Number.isFinite(Number(out.fov))) r.fov = Number(out.fov);
  if (out.lod !== undefined) r.lod = Number(out.lod);
  if (out.res !== undefined) r.res = Number(out.res);
  if (out.camera) {
    const n = out.camera.split(',').map(Number);
    if (n.length === 9 && n.every(Number.isFinite)) {
      r.camera = { eye: n.slice(0, 3), target: n.slice(3, 6), up: n.slice(6, 9), fov: r.fov };
    } else {
      r.cameraError = 'camera= needs 9 comma-separated numbers ex,ey,ez,tx,ty,tz,ux,uy,uz';
    }
  }
  return r;
}

// Rotates v around the unit axis k by angle a (Rodrigues).
export function rotate(v, k, a) {
  const c = Math.cos(a), s = Math.sin(a);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

// Orbit: yaw about the world up axis and pitch about the camera's right axis around the target,
// dolly towards it, pan in the image plane. Fly: the same rotations about the eye, moves along
// the view. All functions return a new camera; `worldUp` is the scene's up vector.
export function orbit(c, dx, dy, worldUp) {
  let off = sub(c.eye, c.target);
  off = rotate(off, worldUp, -dx);
  const right = normalize(cross(scale(off, -1), worldUp));
  const next = rotate(off, right, -dy);
  // Keep away from the poles, where up and the view become parallel.
  if (Math.abs(dot(normalize(next), worldUp)) < 0.995) off = next;
  return { ...c, eye: add(c.target, off), up: worldUp.slice() };
}

export function dolly(c, factor) {
  const off = sub(c.eye, c.target);
  return { ...c, eye: add(c.target, scale(off, factor)) };
}

export function pan(c, dx, dy) {
  const f = cameraFrame(c);
  const dist = length(sub(c.target, c.eye));
  const s = 2 * f.tanHalf * dist;
  const move = add(scale(f.right, -dx * s), scale(f.up, dy * s));
  return { ...c, eye: add(c.eye, move), target: add(c.target, move) };
}

export function look(c, dx, dy, worldUp) {
  let fwd = sub(c.target, c.eye);
  fwd = rotate(fwd, worldUp, -dx);
  const right = normalize(cross(fwd, worldUp));
  const next = rotate(fwd, right, -dy);
  if (Math.abs(dot(normalize(next), worldUp)) < 0.995) fwd = next;
  return { ...c, target: add(c.eye, fwd), up: worldUp.slice() };
}

export function fly(c, forward, strafe, lift, worldUp) {
  const f = cameraFrame(c);
  const move = add(add(scale(f.fwd, forward), scale(f.right, strafe)), scale(worldUp, lift));
  return { ...c, eye: add(c.eye, move), target: add(c.target, move) };
}
