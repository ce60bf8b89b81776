// The dashboard's live preview of a fitted model in WebGL2: the viewer's scene (client/viewer/renderer.h:
// a plane or a sphere under a point light, an orbit camera, the light's small sphere, exposure, the
// material tiled) drawn with the viewer's own shading. The fragment shader is the server's
// GET /v1/jobs/{id}/shader text, btf-export's GLSL ES 3.00 form of the project's shader source
// (srbf_material_eval.glsl's filtered_model and srbf_point_light.glsl's point_lit_model, built into
// the server), after this file's declarations and before its main(); the texture layers are the
// model file's planes in the order that route gives. Through a texture map (btf-texture's, read by
// POST /v1/jobs/{id}/texture-map:decode) the model is read as the viewer's --texture-map reads it
// (srbf_texture_map.glsl, in the same text): at the exemplar coordinates the map gives, at the level
// of detail of the continuous coordinates.
//
// Conventions as the viewer's: orbit positions (theta, phi) in degrees, world direction
// (sin t cos p, cos t, -sin t sin p), y up; the built-in plane spans [-1, 1]^2 in x, z with
// u along x and v along +z ("down the image"). A model of linear values (srgb-decoded) is
// sRGB-encoded for the 8-bit canvas, as the viewer does for an 8-bit target.

import { readModel } from "./btfm.js";

const DEG = Math.PI / 180;
export const DEFAULT_SCENE = Object.freeze({
  camera: { theta: 45, phi: 270, distance: 3.2 },
  light: { theta: 40, phi: 315, distance: 3.0 },
  intensity: 9,
  exposure: 1,
  tiling: 1,
  fov: 45,
  showLight: true,
  mesh: "plane",
});

export function orbitPosition(o) {
  const t = Math.min(Math.max(o.theta, 0.5), 179.5) * DEG, p = o.phi * DEG;
  return [o.distance * Math.sin(t) * Math.cos(p), o.distance * Math.cos(t), -o.distance * Math.sin(t) * Math.sin(p)];
}

function orbitUp(o) {
  const t = Math.min(Math.max(o.theta, 0.5), 179.5) * DEG, p = o.phi * DEG;
  return [-Math.cos(t) * Math.cos(p), Math.sin(t), Math.cos(t) * Math.sin(p)];
}

// ---- matrices (column-major, as GLSL reads them) ----
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const normalize = (a) => {
  const n = Math.hypot(...a);
  return [a[0] / n, a[1] / n, a[2] / n];
};

function multiply(a, b) {
  const out = new Float64Array(16);
  for (let c = 0; c < 4; ++c)
    for (let r = 0; r < 4; ++r) {
      let s = 0;
      for (let k = 0; k < 4; ++k) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
  return out;
}

function lookAt(eye, target, up) {  // glm::lookAtRH
  const f = normalize(sub(target, eye));
  const s = normalize(cross(f, up));
  const u = cross(s, f);
  return Float64Array.of(s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0, -dot(s, eye), -dot(u, eye), dot(f, eye), 1);
}

function perspective(fovy, aspect, near, far) {  // glm::perspectiveRH_NO (OpenGL's clip depth -1..1)
  const t = Math.tan(fovy / 2);
  const m = new Float64Array(16);
  m[0] = 1 / (aspect * t);
  m[5] = 1 / t;
  m[10] = -(far + near) / (far - near);
  m[11] = -1;
  m[14] = -(2 * far * near) / (far - near);
  return m;
}

function scaleTranslate(position, scale) {
  return Float64Array.of(scale, 0, 0, 0, 0, scale, 0, 0, 0, 0, scale, 0, position[0], position[1], position[2], 1);
}

// ---- meshes: the viewer's built-in plane and sphere (client/viewer/mesh.cpp's grid meshes) ----
// Position, normal, tangent (w = handedness), uv per vertex; tangents analytic (dP/du), which the
// viewer derives from the triangles: the same directions on these surfaces.
function gridMesh(nu, nv, at) {
  const vertices = [];
  for (let j = 0; j <= nv; ++j)
    for (let i = 0; i <= nu; ++i) {
      const u = i / nu, v = j / nv;
      const { p, n, t } = at(u, v);
      vertices.push(...p, ...n, ...t, 1, u, v);
    }
  const indices = [];
  for (let j = 0; j < nv; ++j)
    for (let i = 0; i < nu; ++i) {
      const a = j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      indices.push(a, c, b, b, c, d);
    }
  return { vertices: new Float32Array(vertices), indices: new Uint32Array(indices) };
}

const MESHES = {
  plane: () => gridMesh(20, 20, (u, v) => ({ p: [2 * u - 1, 0, 2 * v - 1], n: [0, 1, 0], t: [1, 0, 0] })),
  sphere: (nu = 96, nv = 48) =>
    gridMesh(nu, nv, (u, v) => {
      const phi = 2 * Math.PI * u, theta = Math.PI * v;
      const p = [Math.sin(theta) * Math.sin(phi), Math.cos(theta), Math.sin(theta) * Math.cos(phi)];
      return { p, n: p, t: [Math.cos(phi), 0, -Math.sin(phi)] };
    }),
};

const VERTEX = `#version 300 es
in vec3 position;
in vec3 normal;
in vec4 tangent;
in vec2 uv;
uniform mat4 view_proj;
out vec3 world_position;
out vec3 world_normal;
out vec4 world_tangent;
out vec2 texcoord;
void main() {
  world_position = position;
  world_normal = normal;
  world_tangent = tangent;
  texcoord = uv;
  gl_Position = view_proj * vec4(position, 1.0);
}`;

const MATERIAL_HEAD = `#version 300 es
precision highp float;
precision highp int;
precision highp sampler2DArray;
precision highp usampler2D;
uniform highp sampler2DArray planes;
uniform highp usampler2D texture_map;
#define SRBF_TEXTURE_MAP
`;

// After the model's text: the viewer's srbf_material.frag main() for a mesh, with the level of detail
// from the derivatives of the texel coordinates (GLSL ES 3.00 has no textureQueryLod): the OpenGL
// specification's scale factor, rho = max(|d(uv * size)/dx|, |d(uv * size)/dy|), lod = log2(rho);
// through a map, of the continuous exemplar coordinates, never of the map's jumping ones.
const MATERIAL_MAIN = `
in vec3 world_position;
in vec3 world_normal;
in vec4 world_tangent;
in vec2 texcoord;
uniform vec3 eye;
uniform vec4 light;
uniform float exposure;
uniform float tiling;
uniform bool encode_srgb;
uniform bool mapped;
out vec4 out_color;
void main() {
  vec2 uv = texcoord * tiling;
  vec2 size = vec2(textureSize(planes, 0).xy);
  vec2 continuous = mapped ? continuous_exemplar_uv(uv) : uv;
  vec2 dx = dFdx(continuous * size), dy = dFdy(continuous * size);
  float lod = 0.5 * log2(max(max(dot(dx, dx), dot(dy, dy)), 1e-20));
  if (mapped) uv = exemplar_uv(uv);
  vec3 rgb = point_lit_model(uv, lod, world_position, world_normal, world_tangent, eye, light) * exposure;
  if (encode_srgb) rgb = srgb_encode(rgb);
  out_color = vec4(rgb, 1.0);
}`;

const LIGHT_FRAGMENT = `#version 300 es
precision highp float;
out vec4 out_color;
void main() { out_color = vec4(1.0, 0.92, 0.6, 1.0); }`;

function compile(gl, type, text, what) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, text);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(`the ${what} does not compile: ${gl.getShaderInfoLog(shader)}`);
  return shader;
}

function program(gl, vertexText, fragmentText, what) {
  const p = gl.createProgram();
  const shaders = [compile(gl, gl.VERTEX_SHADER, vertexText, `${what}'s vertex shader`),
                   compile(gl, gl.FRAGMENT_SHADER, fragmentText, `${what}'s fragment shader`)];
  for (const shader of shaders) gl.attachShader(p, shader);
  for (const [i, name] of ["position", "normal", "tangent", "uv"].entries()) gl.bindAttribLocation(p, i, name);
  gl.linkProgram(p);
  for (const shader of shaders) gl.deleteShader(shader);  // freed with the program
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`the ${what} does not link: ${gl.getProgramInfoLog(p)}`);
  return p;
}

// IEEE half from float, round to nearest even (for fp32 models where float textures cannot be filtered).
function toHalf(values) {
  const f32 = new Float32Array(1), u32 = new Uint32Array(f32.buffer);
  const out = new Uint16Array(values.length);
  for (let i = 0; i < values.length; ++i) {
    f32[0] = values[i];
    const x = u32[0], sign = (x >>> 16) & 0x8000, exponent = (x >>> 23) & 0xff, mantissa = x & 0x7fffff;
    let h;
    if (exponent === 0xff) h = sign | 0x7c00 | (mantissa ? 0x200 : 0);
    else {
      const e = exponent - 127 + 15;
      if (e >= 0x1f) h = sign | 0x7c00;
      else if (e <= 0) {
        if (e < -10) h = sign;
        else {
          const m = mantissa | 0x800000, shift = 14 - e;
          let r = m >>> shift;
          const rest = m & ((1 << shift) - 1), halfway = 1 << (shift - 1);
          if (rest > halfway || (rest === halfway && (r & 1))) r += 1;
          h = sign | r;
        }
      } else {
        let r = (e << 10) | (mantissa >>> 13);
        const rest = mantissa & 0x1fff;
        if (rest > 0x1000 || (rest === 0x1000 && (r & 1))) r += 1;
        h = sign | r;
      }
    }
    out[i] = h;
  }
  return out;
}

export class Preview {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL2: the preview cannot be shown");
    this.gl = gl;
    this.floatLinear = !!gl.getExtension("OES_texture_float_linear");
    this.scene = structuredClone(DEFAULT_SCENE);
    this.frames = 0;
    this.meshes = {};
  }

  // Loads the model (an ArrayBuffer of the .btfm file) and its shader description (the /shader
  // route's JSON).
  load(modelBytes, shader) {
    const gl = this.gl;
    const model = readModel(modelBytes);
    // A second load (another filter) replaces the first's programs and texture.
    for (const p of [this.material, this.light]) if (p) gl.deleteProgram(p);
    if (this.texture) gl.deleteTexture(this.texture);
    this.model = model;
    this.shader = shader;
    this.material = program(gl, VERTEX, MATERIAL_HEAD + shader.text + MATERIAL_MAIN, "model's shader");
    this.light = program(gl, VERTEX, LIGHT_FRAGMENT, "light's shader");
    this.encodeSrgb = model.header.color === "srgb-decoded";

    const half = model.half || !this.floatLinear;
    const layers = shader.layers;
    const texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const levels = model.levels;
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, levels.length, half ? gl.RGBA16F : gl.RGBA32F, levels[0].width, levels[0].height, layers.length);
    levels.forEach((level, index) => {
      const texels = level.width * level.height * 4;
      const data = model.half ? new Uint16Array(texels * layers.length) : new Float32Array(texels * layers.length);
      layers.forEach((plane, layer) => data.set(level.planes.subarray(plane * texels, (plane + 1) * texels), layer * texels));
      const upload = half && !model.half ? toHalf(data) : data;
      gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, index, 0, 0, 0, level.width, level.height, layers.length, gl.RGBA,
                       half ? gl.HALF_FLOAT : gl.FLOAT, upload);
    });
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_S, gl.REPEAT);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_T, gl.REPEAT);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_BASE_LEVEL, 0);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAX_LEVEL, levels.length - 1);
    this.texture = texture;
    this.textureBytes = levels.reduce((n, l) => n + l.width * l.height * 4 * layers.length * (half ? 2 : 4), 0);
    if (!this.map) this.setTextureMap(null);
  }

  // Shows the model through a texture map: `bytes` an ArrayBuffer as POST /v1/jobs/{id}/texture-map:decode
  // answers (little-endian uint32 width, height, then X, Y per texel), or null for none (the model
  // repeated). The map is an RG32UI texture read by texelFetch (a 1x1 stand-in when there is none).
  setTextureMap(bytes) {
    const gl = this.gl;
    let width = 1, height = 1, texels = new Uint32Array(2);
    if (bytes) {
      const header = new Uint32Array(bytes, 0, 2);
      [width, height] = header;
      const limit = gl.getParameter(gl.MAX_TEXTURE_SIZE);
      if (width > limit || height > limit) throw new Error(`the map's ${width}×${height} texels exceed this browser's largest texture, ${limit}`);
      if (bytes.byteLength !== 8 + 8 * width * height) throw new Error("the map's answer is not whole");
      texels = new Uint32Array(bytes, 8);
    }
    const texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RG32UI, width, height, 0, gl.RG_INTEGER, gl.UNSIGNED_INT, texels);
    for (const [name, value] of [[gl.TEXTURE_MIN_FILTER, gl.NEAREST], [gl.TEXTURE_MAG_FILTER, gl.NEAREST],
                                 [gl.TEXTURE_WRAP_S, gl.REPEAT], [gl.TEXTURE_WRAP_T, gl.REPEAT]])
      gl.texParameteri(gl.TEXTURE_2D, name, value);
    if (this.map) gl.deleteTexture(this.map);
    this.map = texture;
    this.mapped = !!bytes;
    this.mapSize = bytes ? { width, height } : null;
  }

  mesh(name) {
    if (!this.meshes[name]) {
      const gl = this.gl;
      const data = name === "light" ? MESHES.sphere(16, 8) : MESHES[name]();
      const vao = gl.createVertexArray();
      gl.bindVertexArray(vao);
      const vertices = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, vertices);
      gl.bufferData(gl.ARRAY_BUFFER, data.vertices, gl.STATIC_DRAW);
      const stride = 12 * 4;
      [[0, 3, 0], [1, 3, 3], [2, 4, 6], [3, 2, 10]].forEach(([location, size, offset]) => {
        gl.enableVertexAttribArray(location);
        gl.vertexAttribPointer(location, size, gl.FLOAT, false, stride, offset * 4);
      });
      const indices = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, indices);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, data.indices, gl.STATIC_DRAW);
      gl.bindVertexArray(null);
      this.meshes[name] = { vao, count: data.indices.length };
    }
    return this.meshes[name];
  }

  viewProjection() {
    const s = this.scene;
    const eye = orbitPosition(s.camera);
    const aspect = this.canvas.width / Math.max(1, this.canvas.height);
    return multiply(perspective(s.fov * DEG, aspect, 0.02, 100), lookAt(eye, [0, 0, 0], orbitUp(s.camera)));
  }

  render() {
    if (!this.material) return;
    const gl = this.gl, s = this.scene;
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clearColor(0, 0, 0, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);  // a surface seen from below shades black, as the viewer's culled back faces show
    const viewProj = this.viewProjection();

    gl.useProgram(this.material);
    const u = (name) => gl.getUniformLocation(this.material, name);
    gl.uniformMatrix4fv(u("view_proj"), false, Float32Array.from(viewProj));
    gl.uniform3fv(u("eye"), orbitPosition(s.camera));
    gl.uniform4fv(u("light"), [...orbitPosition(s.light), s.intensity]);
    gl.uniform1f(u("exposure"), s.exposure);
    gl.uniform1f(u("tiling"), s.tiling);
    gl.uniform1i(u("encode_srgb"), this.encodeSrgb ? 1 : 0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.texture);
    gl.uniform1i(u("planes"), 0);
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.map);
    gl.uniform1i(u("texture_map"), 1);
    gl.uniform1i(u("mapped"), this.mapped ? 1 : 0);
    gl.activeTexture(gl.TEXTURE0);
    const mesh = this.mesh(s.mesh);
    gl.bindVertexArray(mesh.vao);
    gl.drawElements(gl.TRIANGLES, mesh.count, gl.UNSIGNED_INT, 0);

    if (s.showLight) {
      gl.useProgram(this.light);
      const m = multiply(viewProj, scaleTranslate(orbitPosition(s.light), 0.04));
      gl.uniformMatrix4fv(gl.getUniformLocation(this.light, "view_proj"), false, Float32Array.from(m));
      const sphere = this.mesh("light");
      gl.bindVertexArray(sphere.vao);
      gl.drawElements(gl.TRIANGLES, sphere.count, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
    this.frames += 1;
    this.canvas.dataset.frames = String(this.frames);
  }

  // Mouse: drag orbits the camera (shift-drag moves the light), the wheel zooms; as the viewer's
  // camera.h: 0.3 degrees per pixel, theta in [1, 179], distance times 0.9 per wheel step in [1.3, 30].
  attachControls(onChange) {
    let last = null;
    this.canvas.addEventListener("pointerdown", (e) => {
      last = { x: e.clientX, y: e.clientY };
      this.canvas.setPointerCapture(e.pointerId);
    });
    this.canvas.addEventListener("pointerup", () => (last = null));
    this.canvas.addEventListener("pointermove", (e) => {
      if (!last) return;
      const dx = e.clientX - last.x, dy = e.clientY - last.y;
      last = { x: e.clientX, y: e.clientY };
      const orbit = e.shiftKey ? this.scene.light : this.scene.camera;
      orbit.phi = (((orbit.phi - dx * 0.3) % 360) + 360) % 360;
      orbit.theta = Math.min(Math.max(orbit.theta - dy * 0.3, 1), 179);
      onChange();
    });
    this.canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const steps = -Math.sign(e.deltaY);
      this.scene.camera.distance = Math.min(Math.max(this.scene.camera.distance * Math.pow(0.9, steps), 1.3), 30);
      onChange();
    }, { passive: false });
  }
}
