//! The 3D viewport on wgpu: the smooth-shaded surface with the
//! deformation's normals (eq. 2), a wireframe overlay, axes and a ground
//! grid, depth-tested.
//!
//! The scene is rendered into a texture of the viewport's size, which egui
//! then shows as an image: the scene gets its own depth buffer whatever
//! egui's render pass has, and the same code draws in the window, in the
//! browser and in the test harness's offscreen renderer.

use crate::display::{Dirty, Display, Vertex};
use crate::gesture::MAX_MASK_OPS;
use eframe::egui;
use eframe::egui_wgpu::{self, wgpu};
use glam::{DMat4, DVec3};
use serde::{Deserialize, Serialize};
use spacewarp::mask::MaskOpSpec;
use wgpu::util::DeviceExt;

const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Lines are pulled this far towards the eye (in normalised depth) so that
/// the wireframe wins over the faces it lies on.
const WIRE_DEPTH_OFFSET: f32 = 2e-4;

/// A vertex of a line: position and colour (linear RGBA).
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    /// Position.
    pub pos: [f32; 3],
    /// Colour.
    pub color: [f32; 4],
}

/// The surface's material: a lit clay, or a matcap (a colour looked up by
/// the normal's direction in the view, generated in the shader: no image).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    /// Warm clay under a key and a fill light.
    #[default]
    Clay,
    /// Red wax: soft wrap-around light and a bright rim.
    Wax,
    /// Jade: light that seems to come through, darker at grazing angles.
    Jade,
    /// Chrome: a sky over a ground with a sharp horizon, reflected.
    Chrome,
    /// The normal in view coordinates as a colour (x red, y green, towards the eye blue).
    Normals,
}

impl Material {
    /// Every material, in the menu's order.
    pub const ALL: [Material; 5] = [Material::Clay, Material::Wax, Material::Jade, Material::Chrome, Material::Normals];

    /// The menu's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Material::Clay => "Clay",
            Material::Wax => "Wax",
            Material::Jade => "Jade",
            Material::Chrome => "Chrome",
            Material::Normals => "Normals",
        }
    }
}

/// How the surface is shaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Shading {
    /// The material.
    pub material: Material,
    /// One normal a face (from the screen-space derivatives of the position),
    /// instead of the vertices' normals interpolated.
    pub flat: bool,
    /// Tint by the surface's curvature, estimated per pixel from the
    /// derivatives of the normal along the position's (κ ≈ ½ Σ ∂n·∂p / |∂p|²
    /// over the screen's two directions): darker in the hollows, lighter on
    /// the ridges, which helps read form.
    pub cavity: bool,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    /// x: orthographic (1) or not; y: the wireframe's depth offset;
    /// z: the material ([`Material`]'s index); w: 1 flat + 2 cavity.
    flags: [f32; 4],
    /// The view's right vector; w: the curvature tint's length scale.
    right: [f32; 4],
    /// The view's up vector.
    up: [f32; 4],
    /// x: the number of the mask's operations shown.
    mask_n: [f32; 4],
    /// The mask's operations, two rows each: (centre, radius) and
    /// (strength, hardness, kind: 0 paint, 1 erase, 2 invert, 0).
    mask: [[f32; 4]; 2 * MAX_MASK_OPS],
}

/// The mask's operations as the shader reads them ([`Uniforms::mask`]).
fn mask_rows(mask: &[MaskOpSpec]) -> [[f32; 4]; 2 * MAX_MASK_OPS] {
    let mut rows = [[0.0; 4]; 2 * MAX_MASK_OPS];
    for (k, op) in mask.iter().take(MAX_MASK_OPS).enumerate() {
        let (d, kind) = match op {
            MaskOpSpec::Paint(d) => (Some(d), 0.0),
            MaskOpSpec::Erase(d) => (Some(d), 1.0),
            MaskOpSpec::Invert => (None, 2.0),
        };
        if let Some(d) = d {
            let c = d.center;
            rows[2 * k] = [c[0] as f32, c[1] as f32, c[2] as f32, d.radius as f32];
            rows[2 * k + 1] = [d.strength as f32, d.hardness as f32, kind, 0.0];
        } else {
            rows[2 * k + 1] = [0.0, 0.0, kind, 0.0];
        }
    }
    rows
}

const SHADER: &str = r"
struct U { view_proj: mat4x4<f32>, eye: vec4<f32>, flags: vec4<f32>, right: vec4<f32>, up: vec4<f32>, mask_n: vec4<f32>, mask: array<vec4<f32>, 256> };
@group(0) @binding(0) var<uniform> u: U;

struct MeshOut { @builtin(position) clip: vec4<f32>, @location(0) normal: vec3<f32>, @location(1) world: vec3<f32> };

@vertex fn vs_mesh(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>) -> MeshOut {
    var o: MeshOut;
    o.clip = u.view_proj * vec4<f32>(pos, 1.0);
    o.normal = normal;
    o.world = pos;
    return o;
}

fn clay(n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let key = normalize(v + vec3<f32>(0.3, 0.2, 0.6));
    let fill = normalize(vec3<f32>(-0.5, -0.3, 0.2));
    let diffuse = max(dot(n, key), 0.0) * 0.75 + max(dot(n, fill), 0.0) * 0.2 + 0.08;
    let h = normalize(key + v);
    let spec = pow(max(dot(n, h), 0.0), 48.0) * 0.25;
    return vec3<f32>(0.80, 0.62, 0.48) * diffuse + vec3<f32>(spec);
}

// The matcaps: functions of the normal in view coordinates m (x right, y up, z towards the eye).
fn matcap(kind: i32, m: vec3<f32>) -> vec3<f32> {
    let z = clamp(m.z, 0.0, 1.0);
    let light = normalize(vec3<f32>(-0.4, 0.55, 0.75));
    let h = pow(max(dot(m, normalize(light + vec3<f32>(0.0, 0.0, 1.0))), 0.0), 60.0);
    if (kind == 1) {
        let wrap = (dot(m, light) + 0.5) / 1.5;
        let rim = pow(1.0 - z, 3.0);
        return vec3<f32>(0.50, 0.13, 0.10) * (0.2 + 0.8 * clamp(wrap, 0.0, 1.0)) + vec3<f32>(0.8, 0.45, 0.35) * rim * 0.5 + vec3<f32>(h * 0.4);
    }
    if (kind == 2) {
        let through = pow(z, 0.6);
        return mix(vec3<f32>(0.05, 0.22, 0.14), vec3<f32>(0.45, 0.85, 0.62), through) + vec3<f32>(h * 0.35);
    }
    if (kind == 3) {
        // The reflected view ray's height: a sky above a horizon, a ground below.
        let r = reflect(vec3<f32>(0.0, 0.0, -1.0), m);
        let sky = mix(vec3<f32>(0.55, 0.65, 0.80), vec3<f32>(0.95, 0.97, 1.0), clamp(r.y, 0.0, 1.0));
        let ground = mix(vec3<f32>(0.28, 0.24, 0.20), vec3<f32>(0.08, 0.07, 0.06), clamp(-r.y * 2.0, 0.0, 1.0));
        return mix(ground, sky, smoothstep(-0.03, 0.03, r.y)) + vec3<f32>(h);
    }
    return m * 0.5 + vec3<f32>(0.5);
}

// The mask at p, folded as spacewarp::mask folds it (eq. 46's μ past the hardness).
fn mask_at(p: vec3<f32>) -> f32 {
    var m = 0.0;
    let n = i32(u.mask_n.x + 0.5);
    for (var k = 0; k < n; k = k + 1) {
        let a = u.mask[2 * k];
        let b = u.mask[2 * k + 1];
        let kind = i32(b.z + 0.5);
        if (kind == 2) {
            m = 1.0 - m;
            continue;
        }
        let x = length(p - a.xyz) / a.w;
        if (x >= 1.0) { continue; }
        var phi = 1.0;
        if (x > b.y) {
            let t = (x - b.y) / (1.0 - b.y);
            phi = 1.0 - t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
        }
        let w = b.x * phi;
        if (kind == 0) { m = 1.0 - (1.0 - m) * (1.0 - w); } else { m = m * (1.0 - w); }
    }
    return m;
}

@fragment fn fs_mesh(i: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Derivatives first, in uniform control flow.
    let px = dpdx(i.world);
    let py = dpdy(i.world);
    let nx = dpdx(i.normal);
    let ny = dpdy(i.normal);
    let mode = i32(u.flags.w + 0.5);
    var v = normalize(u.eye.xyz - i.world);
    if (u.flags.x > 0.5) { v = normalize(u.eye.xyz); }
    var n = normalize(i.normal);
    if (!front) { n = -n; }
    if ((mode & 1) != 0) {
        // The face's own normal, turned towards the eye (the side shown).
        let f = cross(px, py);
        if (dot(f, f) > 0.0) {
            n = normalize(f);
            if (dot(n, v) < 0.0) { n = -n; }
        }
    }
    let kind = i32(u.flags.z + 0.5);
    var color: vec3<f32>;
    if (kind == 0) {
        color = clay(n, v);
    } else {
        let fwd = cross(u.right.xyz, u.up.xyz);
        color = matcap(kind, vec3<f32>(dot(n, u.right.xyz), dot(n, u.up.xyz), dot(n, fwd)));
    }
    if (!front) { color = vec3<f32>(0.35, 0.45, 0.75) * (0.25 + 0.75 * max(dot(n, v), 0.0)); }
    if ((mode & 2) != 0) {
        let kx = dot(nx, px) / max(dot(px, px), 1e-20);
        let ky = dot(ny, py) / max(dot(py, py), 1e-20);
        let k = clamp(0.5 * (kx + ky) * u.right.w, -1.0, 1.0);
        color = color * (1.0 + 0.45 * k);
    }
    if (u.mask_n.x > 0.5) {
        // Masked parts darken towards slate.
        color = mix(color, color * vec3<f32>(0.30, 0.33, 0.42), 0.85 * mask_at(i.world));
    }
    return vec4<f32>(color, 1.0);
}

struct LineOut { @builtin(position) clip: vec4<f32>, @location(0) color: vec4<f32> };

@vertex fn vs_line(@location(0) pos: vec3<f32>, @location(1) color: vec4<f32>) -> LineOut {
    var o: LineOut;
    o.clip = u.view_proj * vec4<f32>(pos, 1.0);
    o.clip.z = o.clip.z - u.flags.y * o.clip.w;
    o.color = color;
    return o;
}

@fragment fn fs_line(i: LineOut) -> @location(0) vec4<f32> { return i.color; }

@vertex fn vs_wire(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>) -> LineOut {
    var o: LineOut;
    o.clip = u.view_proj * vec4<f32>(pos, 1.0);
    o.clip.z = o.clip.z - u.flags.y * o.clip.w;
    o.color = vec4<f32>(0.1, 0.1, 0.12, 0.55);
    return o;
}
";

struct Target {
    size: [u32; 2],
    color: wgpu::Texture,
    depth_view: wgpu::TextureView,
    color_view: wgpu::TextureView,
    id: egui::TextureId,
}

/// The display's arrays on the GPU, with room to grow: the vertices, the
/// triangles (three indices a slot) and, while the wireframe is shown, its
/// lines (six indices a triangle slot, into the same vertices: the slot's
/// edges from a lower to a higher index, each edge of a closed mesh once).
struct Geometry {
    vertices: wgpu::Buffer,
    vertex_room: usize,
    triangles: wgpu::Buffer,
    triangle_room: usize,
    triangle_slots: u32,
    /// The wireframe's lines, when they agree with the triangles.
    wire: Option<wgpu::Buffer>,
}

/// What the viewport sent the GPU of the mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Uploads {
    /// Bytes in the last frame that sent any (vertices, triangles, wireframe).
    pub last: usize,
    /// Bytes in all, since the viewport was made.
    pub total: u64,
    /// Frames that sent everything (a new mesh, or arrays grown past their room).
    pub whole: u64,
}

/// The viewport's GPU resources.
pub struct Gpu {
    mesh_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    wire_pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    target: Option<Target>,
    geometry: Option<Geometry>,
    uploads: Uploads,
}

/// Slots closer than this are sent in one write (the slots between them too).
const MERGE_GAP: u32 = 4;

fn merged(ranges: &[std::ops::Range<u32>]) -> Vec<std::ops::Range<u32>> {
    let mut out: Vec<std::ops::Range<u32>> = Vec::new();
    for r in ranges {
        match out.last_mut() {
            Some(last) if r.start <= last.end + MERGE_GAP => last.end = last.end.max(r.end),
            _ => out.push(r.clone()),
        }
    }
    out
}

/// The wireframe's six indices for a triangle slot.
fn wire_of(t: [u32; 3]) -> [u32; 6] {
    let mut out = [t[0]; 6];
    for k in 0..3 {
        let (a, b) = (t[k], t[(k + 1) % 3]);
        if a < b {
            out[2 * k] = a;
            out[2 * k + 1] = b;
        }
    }
    out
}

/// What one frame draws.
pub struct Scene<'a> {
    /// World to clip.
    pub view_proj: DMat4,
    /// The eye (for orthographic views, the view direction's opposite).
    pub eye: DVec3,
    /// Orthographic projection.
    pub ortho: bool,
    /// Draw the mesh's edges.
    pub wireframe: bool,
    /// Grid, axes and other lines (pairs of vertices).
    pub lines: &'a [LineVertex],
    /// The material, flat or smooth, the curvature tint.
    pub shading: Shading,
    /// The view's right and up vectors (the matcaps' frame).
    pub right_up: (DVec3, DVec3),
    /// The curvature tint's length: a curvature of 1/scale tints fully.
    pub scale: f64,
    /// The mask to tint (the first [`MAX_MASK_OPS`] operations).
    pub mask: &'a [MaskOpSpec],
}

fn pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
    entry: (&str, &str),
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    topology: wgpu::PrimitiveTopology,
    blend: bool,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(entry.0),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some(entry.0),
            compilation_options: Default::default(),
            buffers,
        },
        primitive: wgpu::PrimitiveState { topology, cull_mode: None, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(entry.1),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR,
                blend: blend.then_some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

fn f32x3(p: DVec3) -> [f32; 3] {
    p.as_vec3().to_array()
}

impl Gpu {
    /// Creates the pipelines on the app's wgpu device.
    #[must_use]
    pub fn new(rs: &egui_wgpu::RenderState) -> Self {
        let device = &rs.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("spacewarp viewport"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("viewport"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("uniforms"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        let mesh_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
        };
        let line_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
        };
        let mesh_pipeline = pipeline(
            device,
            &layout,
            &shader,
            ("vs_mesh", "fs_mesh"),
            &[Some(mesh_layout.clone())],
            wgpu::PrimitiveTopology::TriangleList,
            false,
        );
        let line_pipeline = pipeline(
            device,
            &layout,
            &shader,
            ("vs_line", "fs_line"),
            &[Some(line_layout)],
            wgpu::PrimitiveTopology::LineList,
            true,
        );
        let wire_pipeline = pipeline(
            device,
            &layout,
            &shader,
            ("vs_wire", "fs_line"),
            &[Some(mesh_layout)],
            wgpu::PrimitiveTopology::LineList,
            true,
        );
        Self {
            mesh_pipeline,
            line_pipeline,
            wire_pipeline,
            uniforms,
            bind_group,
            target: None,
            geometry: None,
            uploads: Uploads::default(),
        }
    }

    /// Drops the mesh's buffers: the next [`Self::sync`] sends everything.
    pub fn forget_geometry(&mut self) {
        self.geometry = None;
    }

    /// What the viewport sent the GPU so far.
    #[must_use]
    pub fn uploads(&self) -> Uploads {
        self.uploads
    }

    /// Sends the GPU what changed in the display since the last call
    /// ([`Display::take_dirty`]): the written slots' ranges, or everything
    /// when the display is new or its arrays outgrew the buffers (which are
    /// then made with twice the room). The wireframe's lines are kept only
    /// while `wireframe` is on, and made again when it is turned on.
    pub fn sync(&mut self, rs: &egui_wgpu::RenderState, display: &mut Display, wireframe: bool) {
        let dirty = display.take_dirty();
        let (vertices, triangles) = (display.vertices(), display.triangles());
        let fits = self
            .geometry
            .as_ref()
            .is_some_and(|g| vertices.len() <= g.vertex_room && triangles.len() <= g.triangle_room);
        let mut sent = 0usize;
        if dirty.all || !fits {
            self.geometry = Some(Self::make_geometry(rs, vertices, triangles));
            sent += std::mem::size_of_val(vertices) + std::mem::size_of_val(triangles);
            self.uploads.whole += 1;
        } else if let Some(g) = &mut self.geometry {
            sent += Self::write_ranges(rs, g, &dirty, vertices, triangles);
        }
        if let Some(g) = &mut self.geometry {
            g.triangle_slots = triangles.len() as u32;
            if !wireframe {
                g.wire = None;
            } else if g.wire.is_none() {
                let wire: Vec<[u32; 6]> = triangles.iter().map(|t| wire_of(*t)).collect();
                let mut padded = vec![[0u32; 6]; g.triangle_room];
                padded[..wire.len()].copy_from_slice(&wire);
                g.wire = Some(rs.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("wireframe"),
                    contents: bytemuck::cast_slice(&padded),
                    usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::COPY_DST,
                }));
                sent += std::mem::size_of_val(wire.as_slice());
            } else if let Some(wire) = &g.wire {
                for r in merged(&dirty.triangles) {
                    let w: Vec<[u32; 6]> =
                        triangles[r.start as usize..r.end as usize].iter().map(|t| wire_of(*t)).collect();
                    rs.queue.write_buffer(wire, u64::from(r.start) * 24, bytemuck::cast_slice(&w));
                    sent += std::mem::size_of_val(w.as_slice());
                }
            }
        }
        if sent > 0 {
            self.uploads.last = sent;
            self.uploads.total += sent as u64;
        }
    }

    /// Buffers for the display's arrays with twice their room, filled.
    fn make_geometry(rs: &egui_wgpu::RenderState, vertices: &[Vertex], triangles: &[[u32; 3]]) -> Geometry {
        let device = &rs.device;
        let (vertex_room, triangle_room) = ((2 * vertices.len()).max(64), (2 * triangles.len()).max(64));
        let buffer = |label: &str, size: usize, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let g = Geometry {
            vertices: buffer("vertices", vertex_room * std::mem::size_of::<Vertex>(), wgpu::BufferUsages::VERTEX),
            vertex_room,
            triangles: buffer("triangles", triangle_room * 12, wgpu::BufferUsages::INDEX),
            triangle_room,
            triangle_slots: triangles.len() as u32,
            wire: None,
        };
        rs.queue.write_buffer(&g.vertices, 0, bytemuck::cast_slice(vertices));
        rs.queue.write_buffer(&g.triangles, 0, bytemuck::cast_slice(triangles));
        g
    }

    /// Writes the dirty ranges (merged across small gaps); the bytes sent.
    fn write_ranges(
        rs: &egui_wgpu::RenderState,
        g: &Geometry,
        dirty: &Dirty,
        vertices: &[Vertex],
        triangles: &[[u32; 3]],
    ) -> usize {
        let mut sent = 0;
        for r in merged(&dirty.vertices) {
            let bytes: &[u8] = bytemuck::cast_slice(&vertices[r.start as usize..r.end as usize]);
            rs.queue.write_buffer(&g.vertices, u64::from(r.start) * std::mem::size_of::<Vertex>() as u64, bytes);
            sent += bytes.len();
        }
        for r in merged(&dirty.triangles) {
            let bytes: &[u8] = bytemuck::cast_slice(&triangles[r.start as usize..r.end as usize]);
            rs.queue.write_buffer(&g.triangles, u64::from(r.start) * 12, bytes);
            sent += bytes.len();
        }
        sent
    }

    /// Renders the scene into a texture of `size` pixels; returns its egui id.
    pub fn render(&mut self, rs: &egui_wgpu::RenderState, size: [u32; 2], scene: &Scene<'_>) -> egui::TextureId {
        let device = &rs.device;
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        if self.target.as_ref().is_none_or(|t| t.size != size) {
            let texture = |format, usage| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("viewport"),
                    size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            let color = texture(COLOR, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING);
            let depth = texture(DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT);
            let color_view = color.create_view(&Default::default());
            let depth_view = depth.create_view(&Default::default());
            let mut renderer = rs.renderer.write();
            let id = match self.target.take() {
                Some(old) => {
                    renderer.update_egui_texture_from_wgpu_texture(
                        device,
                        &color_view,
                        wgpu::FilterMode::Linear,
                        old.id,
                    );
                    old.id
                }
                None => renderer.register_native_texture(device, &color_view, wgpu::FilterMode::Linear),
            };
            self.target = Some(Target { size, color, depth_view, color_view, id });
        }
        let Some(target) = &self.target else { return egui::TextureId::default() };
        let vp = scene.view_proj.as_mat4();
        let (right, up) = scene.right_up;
        let uniforms = Uniforms {
            view_proj: vp.to_cols_array_2d(),
            eye: [scene.eye.x as f32, scene.eye.y as f32, scene.eye.z as f32, 1.0],
            flags: [
                f32::from(u8::from(scene.ortho)),
                WIRE_DEPTH_OFFSET,
                scene.shading.material as u8 as f32,
                f32::from(u8::from(scene.shading.flat) + 2 * u8::from(scene.shading.cavity)),
            ],
            right: [right.x as f32, right.y as f32, right.z as f32, scene.scale as f32],
            up: [up.x as f32, up.y as f32, up.z as f32, 0.0],
            mask_n: [scene.mask.len().min(MAX_MASK_OPS) as f32, 0.0, 0.0, 0.0],
            mask: mask_rows(scene.mask),
        };
        rs.queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&uniforms));
        let lines = (!scene.lines.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("lines"),
                contents: bytemuck::cast_slice(scene.lines),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("viewport") });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("viewport"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r: 0.16, g: 0.17, b: 0.19, a: 1.0 }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            if let Some(g) = &self.geometry {
                pass.set_pipeline(&self.mesh_pipeline);
                pass.set_vertex_buffer(0, g.vertices.slice(..));
                pass.set_index_buffer(g.triangles.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..3 * g.triangle_slots, 0, 0..1);
                if let (true, Some(wire)) = (scene.wireframe, &g.wire) {
                    pass.set_pipeline(&self.wire_pipeline);
                    pass.set_index_buffer(wire.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(0..6 * g.triangle_slots, 0, 0..1);
                }
            }
            if let Some(lines) = &lines {
                pass.set_pipeline(&self.line_pipeline);
                pass.set_vertex_buffer(0, lines.slice(..));
                pass.draw(0..scene.lines.len() as u32, 0..1);
            }
        }
        rs.queue.submit([encoder.finish()]);
        let _ = &target.color;
        target.id
    }
}

/// The ground grid (the plane z = `z`, `n` lines each way over `half` around
/// the origin) and the axes, as lines.
#[must_use]
pub fn grid_and_axes(half: f64, n: u32, z: f64, grid: bool, axes: bool) -> Vec<LineVertex> {
    let mut out = Vec::new();
    let mut line = |a: DVec3, b: DVec3, color: [f32; 4]| {
        out.push(LineVertex { pos: f32x3(a), color });
        out.push(LineVertex { pos: f32x3(b), color });
    };
    if grid {
        let n = n.max(1);
        for i in 0..=n {
            let t = -half + 2.0 * half * f64::from(i) / f64::from(n);
            let c = [0.5, 0.5, 0.55, 0.35];
            line(DVec3::new(t, -half, z), DVec3::new(t, half, z), c);
            line(DVec3::new(-half, t, z), DVec3::new(half, t, z), c);
        }
    }
    if axes {
        let l = half;
        line(DVec3::new(0.0, 0.0, z), DVec3::new(l, 0.0, z), [0.9, 0.2, 0.2, 1.0]);
        line(DVec3::new(0.0, 0.0, z), DVec3::new(0.0, l, z), [0.2, 0.8, 0.2, 1.0]);
        line(DVec3::new(0.0, 0.0, z), DVec3::new(0.0, 0.0, z + l), [0.25, 0.4, 1.0, 1.0]);
    }
    out
}
