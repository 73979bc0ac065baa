//! The wgpu backend: `shaders/simulate.wgsl` integrates one (design, scenario) run per
//! invocation in f32, with every state and accumulator in registers, the road profiles in one
//! shared read-only buffer and the W_k coefficients (computed in f64 here) in a uniform.
//!
//! Following wgpu's `repeated_compute` example, the device, pipeline and buffers are created
//! once and reused; a call uploads the designs (and the roads only when they changed: an
//! optimisation's generations share one road set), clears the progress counters on the device,
//! records dispatches of at most [`STEPS_PER_DISPATCH`] steps each (the state stays on the
//! device between them), and in the last encoder copies each dispatch's partial sums and the
//! maxima to a staging buffer and resolves the timestamps; one wait, one map, and the host adds
//! the partial sums in f64. Batches larger than the device's buffer limits are processed in
//! chunks; grids wider than 65 535 workgroups are laid out in 2-D. Every wait on the device has
//! a timeout, validation errors are caught with error scopes, and after any failure the
//! buffers are dropped so that the next call starts clean.

use super::{Batch, Evaluator};
use crate::error::{Error, Result};
use crate::metrics::{Metrics, REDUCTION_COUNT};
use crate::model::PARAM_COUNT;
use crate::weighting::{DeltaBiquad, SECTIONS};
use bytemuck::{Pod, Zeroable};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Invocations per workgroup.
pub const WORKGROUP_SIZE: u32 = 64;
/// Offsets (× runs: the state buffer is structure-of-arrays) of the words each run keeps on
/// the device between dispatches.
pub mod words {
    use crate::model::DOF;
    use crate::weighting::SECTIONS;
    /// The 8 position states.
    pub const POS: u32 = 0;
    /// The 8 velocities.
    pub const VEL: u32 = POS + DOF as u32;
    /// The head's W_k cascade: ξ1, ξ2 per section.
    pub const WK_HEAD: u32 = VEL + DOF as u32;
    /// The sprung mass's W_k cascade.
    pub const WK_SPRUNG: u32 = WK_HEAD + 2 * SECTIONS as u32;
    /// The 4 running maxima, in [`crate::metrics::r`] order.
    pub const MAX: u32 = WK_SPRUNG + 2 * SECTIONS as u32;
}
/// f32 words of per-run state kept between dispatches: 16 states, 2 × 8 W_k delays, 4 maxima.
pub const STATE_WORDS: u32 = words::MAX + MAX_COUNT as u32;
/// Running sums among the reductions: they come first in [`crate::metrics::r`], up to the
/// first maximum.
pub const SUM_COUNT: usize = crate::metrics::r::MAX_AWH;
/// Running maxima among the reductions.
pub const MAX_COUNT: usize = REDUCTION_COUNT - SUM_COUNT;
/// RK4 steps per dispatch: 1 s of simulated time at dt = 0.5 ms. Short enough that no single
/// dispatch trips a display driver's watchdog even for 100 000 runs on a small GPU.
pub const STEPS_PER_DISPATCH: u32 = 2000;
/// Dispatches recorded per submission.
const DISPATCHES_PER_SUBMIT: usize = 8;
/// Workgroups per grid dimension allowed by WebGPU.
const MAX_WORKGROUPS_PER_DIM: u32 = 65_535;

/// The constants the shader takes from Rust, as WGSL: every index it uses (parameter slots,
/// body indices, reduction slots, state words, the W_k section count).
pub fn shader_prelude() -> String {
    use crate::metrics::r;
    use crate::model::{body, DOF, PARAM_NAMES};
    use crate::weighting::SECTIONS;
    let mut out = String::new();
    let mut c = |name: &str, value: usize| {
        out.push_str(&format!("const {name}: u32 = {value}u;\n"));
    };
    c("WORKGROUP_SIZE", WORKGROUP_SIZE as usize);
    c("DOF", DOF);
    c("SECTIONS", SECTIONS);
    c("PARAM_COUNT", PARAM_COUNT);
    for (i, name) in PARAM_NAMES.iter().enumerate() {
        c(&format!("P_{}", name.to_uppercase()), i);
    }
    for (name, value) in [
        ("B_UNSPRUNG", body::UNSPRUNG),
        ("B_SPRUNG", body::SPRUNG),
        ("B_SEAT", body::SEAT),
        ("B_UPPER_TORSO", body::UPPER_TORSO),
        ("B_HEAD", body::HEAD),
        ("SUM_COUNT", SUM_COUNT),
        ("MAX_COUNT", MAX_COUNT),
        ("R_SUM_AWH2", r::SUM_AWH2),
        ("R_SUM_AWH4", r::SUM_AWH4),
        ("R_SUM_AH2", r::SUM_AH2),
        ("R_SUM_AUT2", r::SUM_AUT2),
        ("R_SUM_ASEAT2", r::SUM_ASEAT2),
        ("R_SUM_SUSP2", r::SUM_SUSP2),
        ("R_SUM_TYRE2", r::SUM_TYRE2),
        ("R_SUM_AWS2", r::SUM_AWS2),
        ("R_MAX_AWH", r::MAX_AWH),
        ("R_MAX_ASEAT", r::MAX_ASEAT),
        ("R_MAX_SUSP", r::MAX_SUSP),
        ("R_MAX_TYRE", r::MAX_TYRE),
        ("W_POS", words::POS as usize),
        ("W_VEL", words::VEL as usize),
        ("W_WK_HEAD", words::WK_HEAD as usize),
        ("W_WK_SPRUNG", words::WK_SPRUNG as usize),
        ("W_MAX", words::MAX as usize),
        ("STATE_WORDS", STATE_WORDS as usize),
    ] {
        c(name, value);
    }
    out
}

/// The shader source with [`shader_prelude`] prepended: the one string that feeds both the
/// pipeline and the naga validation test.
pub fn shader_source() -> String {
    format!("{}{}", shader_prelude(), shader_body())
}

/// `shaders/simulate.wgsl` as written (without the prelude).
pub fn shader_body() -> &'static str {
    include_str!("../../shaders/simulate.wgsl")
}

/// One W_k section in delta form ([`crate::weighting::DeltaBiquad`]) as the shader reads it,
/// padded to 32 bytes for the uniform array stride.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuBiquad {
    pub d: f32,
    pub g0: f32,
    pub g1: f32,
    pub alpha0: f32,
    pub alpha1: f32,
    /// Sample period T (s).
    pub t: f32,
    pub pad0: f32,
    pub pad1: f32,
}

/// The uniform block `RunConstants` of the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct RunConstants {
    pub wk: [GpuBiquad; SECTIONS],
    /// N, samples per run.
    pub steps: u32,
    pub steps_per_dispatch: u32,
    /// Runs in this chunk.
    pub jobs: u32,
    pub n_scenarios: u32,
    /// Invocations per grid row (2-D layout of large grids).
    pub row_stride: u32,
    /// Global index of this chunk's first run.
    pub job_offset: u32,
    /// RK4 step (s).
    pub dt: f32,
    pub pad0: f32,
}

/// Per-scenario road access as the shader reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct ScenarioGpu {
    /// High part of the road advance per half step (grid units), with 12 significant bits so
    /// that the shader's split products `m_hi·4096·adv_hi` and `m_lo·adv_hi` are exact in f32.
    pub adv_hi: f32,
    /// The rest of the advance.
    pub adv_lo: f32,
    /// First word of this scenario's profile in the road buffer.
    pub road_offset: u32,
    /// Index of the profile's last point.
    pub road_last: u32,
}

/// Splits an advance so that its high part has 12 significant bits.
pub fn split_advance(adv: f64) -> (f32, f32) {
    if adv == 0.0 {
        return (0.0, 0.0);
    }
    let e = adv.abs().log2().floor();
    let quantum = 2f64.powf(e - 11.0);
    let hi = (adv / quantum).round() * quantum;
    (hi as f32, (adv - hi) as f32)
}

/// What the adapter search found, for `ridepop devices`.
pub fn list_adapters() -> Vec<String> {
    let (_, mut adapters) = enumerate();
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let info = a.get_info();
            let l = a.limits();
            format!(
                "{i}: {} | backend {:?} | type {:?} | driver {} {} | max storage binding {} MiB | max workgroups/dim {} | timestamps {}",
                info.name,
                info.backend,
                info.device_type,
                info.driver,
                info.driver_info,
                l.max_storage_buffer_binding_size / (1 << 20),
                l.max_compute_workgroups_per_dimension,
                a.features().contains(wgpu::Features::TIMESTAMP_QUERY)
            )
        })
        .collect()
}

/// All adapters of the backends named by `WGPU_BACKEND` (all when unset), filtered by
/// `WGPU_ADAPTER_NAME` (a case-insensitive substring) when set.
fn enumerate() -> (wgpu::Instance, Vec<wgpu::Adapter>) {
    // GL is left out unless asked for: its compute support is patchy and it prints noise
    // without a display.
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends,
        ..wgpu::InstanceDescriptor::new_without_display_handle_from_env()
    });
    let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
    if let Ok(name) = std::env::var("WGPU_ADAPTER_NAME") {
        let name = name.to_lowercase();
        adapters.retain(|a| a.get_info().name.to_lowercase().contains(&name));
    }
    (instance, adapters)
}

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// Several GPU devices evaluating one batch: the designs are split into contiguous parts,
/// one per device, run at the same time, and the rows come back in the batch's order.
pub struct MultiGpu {
    parts: Vec<GpuEvaluator>,
}

impl MultiGpu {
    pub fn new(parts: Vec<GpuEvaluator>) -> Self {
        Self { parts }
    }
}

impl Evaluator for MultiGpu {
    fn describe(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| p.describe()).collect();
        format!("{} devices: {}", self.parts.len(), names.join("; "))
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        let mut rows = Vec::new();
        self.evaluate_into(batch, &mut rows)?;
        Ok(rows)
    }

    /// Each device evaluates a contiguous range of designs; on a failure `done` keeps the
    /// parts before the failed one and what the failed one finished.
    fn evaluate_into(&self, batch: &Batch, done: &mut Vec<Metrics>) -> Result<()> {
        let n = batch.designs().len();
        let k = self.parts.len().min(n.max(1));
        let ranges: Vec<std::ops::Range<usize>> =
            (0..k).map(|i| i * n / k..(i + 1) * n / k).collect();
        let results: Vec<(Vec<Metrics>, Result<()>)> = std::thread::scope(|scope| {
            let handles: Vec<_> = ranges
                .iter()
                .zip(&self.parts)
                .map(|(r, dev)| {
                    let part = batch.design_range(r.clone());
                    scope.spawn(move || {
                        let mut rows = Vec::new();
                        let result = dev.evaluate_into(&part, &mut rows);
                        (rows, result)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        (
                            Vec::new(),
                            Err(Error::Gpu("a device thread panicked".into())),
                        )
                    })
                })
                .collect()
        });
        done.clear();
        done.reserve(batch.len());
        for (rows, result) in results {
            done.extend(rows);
            result?;
        }
        Ok(())
    }

    fn last_kernel_seconds(&self) -> Option<f64> {
        self.parts
            .iter()
            .filter_map(|p| p.last_kernel_seconds())
            .reduce(f64::max)
    }
}

/// Device buffers, reused across calls while large enough.
struct Buffers {
    jobs: u64,
    /// Dispatch slots of partial sums per run.
    slots: u64,
    designs: u64,
    scenarios: u64,
    road: u64,
    uniform: wgpu::Buffer,
    params: wgpu::Buffer,
    scenario: wgpu::Buffer,
    road_buf: wgpu::Buffer,
    /// The road set now in `road_buf` (held, so that the identity test cannot be fooled by a
    /// freed and reused allocation), with each road's first word there.
    uploaded_roads: Option<(Arc<Vec<crate::road::RoadProfile>>, Vec<u32>)>,
    state: wgpu::Buffer,
    progress: wgpu::Buffer,
    partials: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// Timestamp resolve target and its mappable copy (when the adapter has timestamps).
    timestamps: Option<(wgpu::Buffer, wgpu::Buffer)>,
    bind_group: wgpu::BindGroup,
}

/// The GPU backend.
pub struct GpuEvaluator {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    timestamps: Option<wgpu::QuerySet>,
    buffers: Mutex<Option<Buffers>>,
    last_kernel: Mutex<Option<f64>>,
    lost: Arc<Mutex<Option<String>>>,
    tuning: Mutex<Tuning>,
    /// Road sets uploaded so far (see [`GpuEvaluator::road_uploads`]).
    road_uploads: std::sync::atomic::AtomicUsize,
}

/// Overrides of the device-derived layout, so tests can exercise chunking and the 2-D grid
/// with small batches.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tuning {
    /// Most runs per chunk (default: what the device's buffer limits allow).
    pub max_chunk_jobs: Option<u64>,
    /// Most workgroups along x before the grid wraps into y (default 65 535).
    pub max_groups_x: Option<u32>,
    /// Wait limit per chunk (default: 60 s plus 1 µs per 100 run-steps).
    pub timeout: Option<Duration>,
    /// Fail the call at this chunk (0-based) as a lost device would, so tests can check what
    /// the chunks before it keep.
    pub fail_at_chunk: Option<usize>,
}

impl GpuEvaluator {
    /// Opens the best adapter: a discrete GPU first. A CPU-type adapter (lavapipe, llvmpipe,
    /// WARP) is used only if `allow_cpu_adapter` (an explicit `--backend gpu`), since the CPU
    /// backend beats it.
    pub fn new(allow_cpu_adapter: bool) -> Result<Self> {
        Self::with_shader(allow_cpu_adapter, &shader_source())
    }

    /// As [`GpuEvaluator::new`] with another kernel source (tests use it to check that a
    /// broken shader is reported, not panicked on).
    pub fn with_shader(allow_cpu_adapter: bool, source: &str) -> Result<Self> {
        let (_instance, mut adapters) = enumerate();
        if adapters.is_empty() {
            let hint = match std::env::var("WGPU_ADAPTER_NAME") {
                Ok(n) => format!("no adapter matches WGPU_ADAPTER_NAME={n}"),
                Err(_) => "wgpu found no adapter (on Linux without a GPU, install mesa-vulkan-drivers for lavapipe)".into(),
            };
            return Err(Error::NoGpu(hint));
        }
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let adapter = adapters.remove(0);
        let info = adapter.get_info();
        if info.device_type == wgpu::DeviceType::Cpu && !allow_cpu_adapter {
            return Err(Error::NoGpu(format!(
                "only a CPU-emulated adapter ({}) was found; the CPU backend is faster",
                info.name
            )));
        }
        Self::on_adapter(adapter, source)
    }

    /// Opens one device on each adapter of the best kind (every discrete GPU of the node,
    /// say), or on the adapters `devices` names by their index in `ridepop devices`' list
    /// (an index may repeat: two devices on one adapter).
    pub fn open_devices(allow_cpu_adapter: bool, devices: Option<&[usize]>) -> Result<Vec<Self>> {
        let (_instance, mut adapters) = enumerate();
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(best) = adapters.first().map(|a| rank(a.get_info().device_type)) else {
            return Self::new(allow_cpu_adapter).map(|g| vec![g]);
        };
        let chosen: Vec<wgpu::Adapter> = match devices {
            Some(list) => list
                .iter()
                .map(|&i| {
                    adapters.get(i).cloned().ok_or_else(|| {
                        Error::NoGpu(format!(
                            "--devices {i}: there are {} adapters (0 to {}; see `ridepop devices`)",
                            adapters.len(),
                            adapters.len().saturating_sub(1)
                        ))
                    })
                })
                .collect::<Result<_>>()?,
            None => adapters
                .iter()
                .filter(|a| rank(a.get_info().device_type) == best)
                .cloned()
                .collect(),
        };
        if let Some(cpu) = chosen
            .iter()
            .find(|a| a.get_info().device_type == wgpu::DeviceType::Cpu)
        {
            if !allow_cpu_adapter {
                return Err(Error::NoGpu(format!(
                    "only a CPU-emulated adapter ({}) was found; the CPU backend is faster",
                    cpu.get_info().name
                )));
            }
        }
        chosen
            .into_iter()
            .map(|a| Self::on_adapter(a, &shader_source()))
            .collect()
    }

    /// A device, pipeline and buffers on `adapter`.
    fn on_adapter(adapter: wgpu::Adapter, source: &str) -> Result<Self> {
        let info = adapter.get_info();
        let supported = adapter.limits();
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: supported.max_storage_buffer_binding_size,
            max_buffer_size: supported.max_buffer_size,
            // The kernel binds six storage buffers (downlevel defaults allow four).
            max_storage_buffers_per_shader_stage: 6,
            max_compute_workgroups_per_dimension: supported.max_compute_workgroups_per_dimension,
            ..wgpu::Limits::downlevel_defaults()
        };
        if supported.max_storage_buffers_per_shader_stage < 6 {
            return Err(Error::NoGpu(format!(
                "{} allows {} storage buffers per shader stage; the kernel needs 6",
                info.name, supported.max_storage_buffers_per_shader_stage
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ridepop"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::NoGpu(format!("{} refused a device: {e}", info.name)))?;
        let lost = Arc::new(Mutex::new(None));
        let lost_cb = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            *lost_cb.lock().unwrap_or_else(|p| p.into_inner()) =
                Some(format!("device lost ({reason:?}): {msg}"));
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("simulate.wgsl"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let ro = wgpu::BufferBindingType::Storage { read_only: true };
        let rw = wgpu::BufferBindingType::Storage { read_only: false };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ridepop"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, ro),
                entry(2, ro),
                entry(3, ro),
                entry(4, rw),
                entry(5, rw),
                entry(6, rw),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ridepop"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("simulate"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("simulate"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!(
                "shader or pipeline rejected by {}: {e}",
                info.name
            )));
        }
        let timestamps = (!features.is_empty()).then(|| {
            device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("kernel time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            })
        });
        Ok(Self {
            device,
            queue,
            pipeline,
            layout,
            info,
            limits,
            timestamps,
            buffers: Mutex::new(None),
            last_kernel: Mutex::new(None),
            lost,
            tuning: Mutex::new(Tuning::default()),
            road_uploads: Default::default(),
        })
    }

    /// How many times a road set was uploaded: once per distinct set while the buffers last
    /// (batches made with [`Batch::with_designs`] share theirs).
    pub fn road_uploads(&self) -> usize {
        self.road_uploads.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Sets layout overrides (see [`Tuning`]).
    pub fn set_tuning(&self, tuning: Tuning) {
        *self.tuning.lock().unwrap_or_else(|p| p.into_inner()) = tuning;
    }

    fn tuning(&self) -> Tuning {
        *self.tuning.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Destroys the device, as a driver reset would: later calls must report the loss.
    /// For tests of that error path.
    #[doc(hidden)]
    pub fn destroy_device_for_test(&self) {
        self.device.destroy();
    }

    /// The adapter's name and type.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Largest number of runs one chunk may hold under the device's buffer limits, with
    /// `slots` dispatches' partial sums per run.
    fn max_chunk_jobs(&self, slots: u64) -> u64 {
        let binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        let per_job = (STATE_WORDS as u64).max(slots * SUM_COUNT as u64) * 4;
        let device_max = (binding / per_job)
            .max(1)
            .min(MAX_WORKGROUPS_PER_DIM as u64 * MAX_WORKGROUPS_PER_DIM as u64);
        self.tuning()
            .max_chunk_jobs
            .map_or(device_max, |cap| cap.clamp(1, device_max))
    }

    fn ensure_buffers(
        &self,
        slot: &mut Option<Buffers>,
        jobs: u64,
        slots: u64,
        designs: u64,
        scenarios: u64,
        road: u64,
    ) {
        if let Some(b) = slot.as_ref() {
            if b.jobs >= jobs
                && b.slots >= slots
                && b.designs >= designs
                && b.scenarios >= scenarios
                && b.road >= road
            {
                return;
            }
        }
        let grow = |have: Option<u64>, need: u64| have.map_or(need, |h| h.max(need));
        let old = slot.as_ref();
        let jobs = grow(old.map(|b| b.jobs), jobs);
        let slots = grow(old.map(|b| b.slots), slots);
        let designs = grow(old.map(|b| b.designs), designs);
        let scenarios = grow(old.map(|b| b.scenarios), scenarios);
        let road = grow(old.map(|b| b.road), road);
        let d = &self.device;
        let buf = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16),
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let uniform = buf(
            "constants",
            std::mem::size_of::<RunConstants>() as u64,
            U::UNIFORM | U::COPY_DST,
        );
        let params = buf(
            "params",
            designs * PARAM_COUNT as u64 * 4,
            U::STORAGE | U::COPY_DST,
        );
        let scenario = buf(
            "scenarios",
            scenarios * std::mem::size_of::<ScenarioGpu>() as u64,
            U::STORAGE | U::COPY_DST,
        );
        let road_buf = buf("road", road * 4, U::STORAGE | U::COPY_DST);
        let state = buf(
            "state",
            jobs * STATE_WORDS as u64 * 4,
            U::STORAGE | U::COPY_SRC,
        );
        let progress = buf("progress", jobs * 4, U::STORAGE | U::COPY_DST);
        let partials = buf(
            "partial sums",
            slots * SUM_COUNT as u64 * jobs * 4,
            U::STORAGE | U::COPY_SRC,
        );
        let staging = buf(
            "staging",
            (slots * SUM_COUNT as u64 + MAX_COUNT as u64) * jobs * 4,
            U::MAP_READ | U::COPY_DST,
        );
        let timestamps = self.timestamps.as_ref().map(|_| {
            (
                buf("timestamps", 16, U::QUERY_RESOLVE | U::COPY_SRC),
                buf("timestamps read", 16, U::MAP_READ | U::COPY_DST),
            )
        });
        let bind_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ridepop"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: scenario.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: road_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: state.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: progress.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 6,
                    resource: partials.as_entire_binding(),
                },
            ],
        });
        *slot = Some(Buffers {
            jobs,
            slots,
            designs,
            scenarios,
            road,
            uniform,
            params,
            scenario,
            road_buf,
            uploaded_roads: None,
            state,
            progress,
            partials,
            staging,
            timestamps,
            bind_group,
        });
    }

    fn check_lost(&self) -> Result<()> {
        match self.lost.lock().unwrap_or_else(|p| p.into_inner()).clone() {
            Some(msg) => Err(Error::Gpu(format!("{}: {msg}", self.info.name))),
            None => Ok(()),
        }
    }

    /// Waits for the queue with a timeout scaled to the work submitted.
    fn wait(&self, index: wgpu::SubmissionIndex, timeout: Duration) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: Some(timeout),
            })
            .map_err(|e| {
                Error::Gpu(format!(
                    "waiting for {} failed after at most {:.3} s: {e}",
                    self.info.name,
                    timeout.as_secs_f64()
                ))
            })?;
        self.check_lost()
    }

    /// Runs one chunk of `jobs` runs starting at global run `offset`; returns their
    /// reductions (sums added over the dispatches in f64) and the kernel time if timed.
    fn run_chunk(
        &self,
        bufs: &Buffers,
        batch: &Batch,
        offset: u64,
        jobs: u64,
        wk: [GpuBiquad; SECTIONS],
        timeout: Duration,
    ) -> Result<(Vec<[f64; REDUCTION_COUNT]>, Option<f64>)> {
        let groups = (jobs as u32).div_ceil(WORKGROUP_SIZE);
        let max_x = self
            .tuning()
            .max_groups_x
            .unwrap_or(MAX_WORKGROUPS_PER_DIM)
            .clamp(1, MAX_WORKGROUPS_PER_DIM);
        let (gx, gy) = if groups <= max_x {
            (groups, 1)
        } else {
            (max_x, groups.div_ceil(max_x))
        };
        let constants = RunConstants {
            wk,
            steps: batch.steps() as u32,
            steps_per_dispatch: STEPS_PER_DISPATCH,
            jobs: jobs as u32,
            n_scenarios: batch.scenarios().len() as u32,
            row_stride: gx * WORKGROUP_SIZE,
            job_offset: offset as u32,
            dt: batch.settings().dt as f32,
            pad0: 0.0,
        };
        self.queue
            .write_buffer(&bufs.uniform, 0, bytemuck::bytes_of(&constants));
        let dispatches = batch.steps().div_ceil(STEPS_PER_DISPATCH as usize);
        let sums_bytes = dispatches as u64 * SUM_COUNT as u64 * jobs * 4;
        let max_bytes = MAX_COUNT as u64 * jobs * 4;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut last = None;
        let mut done = 0;
        while done < dispatches {
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("simulate"),
                });
            if done == 0 {
                encoder.clear_buffer(&bufs.progress, 0, Some(jobs * 4));
            }
            let count = DISPATCHES_PER_SUBMIT.min(dispatches - done);
            for i in 0..count {
                let global = done + i;
                let timestamp_writes = self.timestamps.as_ref().and_then(|qs| {
                    let begin = (global == 0).then_some(0);
                    let end = (global + 1 == dispatches).then_some(1);
                    (begin.is_some() || end.is_some()).then_some(wgpu::ComputePassTimestampWrites {
                        query_set: qs,
                        beginning_of_pass_write_index: begin,
                        end_of_pass_write_index: end,
                    })
                });
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("rk4"),
                    timestamp_writes,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bufs.bind_group, &[]);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            done += count;
            if done == dispatches {
                // The results and the kernel time, in the same submission as the last pass.
                encoder.copy_buffer_to_buffer(&bufs.partials, 0, &bufs.staging, 0, sums_bytes);
                encoder.copy_buffer_to_buffer(
                    &bufs.state,
                    words::MAX as u64 * jobs * 4,
                    &bufs.staging,
                    sums_bytes,
                    max_bytes,
                );
                if let (Some(qs), Some((resolve, read))) = (&self.timestamps, &bufs.timestamps) {
                    encoder.resolve_query_set(qs, 0..2, resolve, 0);
                    encoder.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
                }
            }
            last = Some(self.queue.submit([encoder.finish()]));
        }
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!(
                "{} rejected the dispatch: {e}",
                self.info.name
            )));
        }
        let map = |buffer: &wgpu::Buffer, bytes: u64| {
            let (tx, rx) = std::sync::mpsc::channel();
            buffer
                .slice(0..bytes)
                .map_async(wgpu::MapMode::Read, move |r| {
                    let _ = tx.send(r);
                });
            rx
        };
        let results = map(&bufs.staging, sums_bytes + max_bytes);
        let ticks = bufs.timestamps.as_ref().map(|(_, read)| map(read, 16));
        self.wait(last.expect("at least one dispatch"), timeout)?;
        results
            .recv_timeout(timeout)
            .map_err(|_| Error::Gpu("the readback buffer never mapped".into()))?
            .map_err(|e| Error::Gpu(format!("mapping the readback buffer failed: {e}")))?;
        let words: Vec<f32> = {
            let view = bufs
                .staging
                .slice(0..sums_bytes + max_bytes)
                .get_mapped_range()
                .map_err(|e| Error::Gpu(format!("reading the readback buffer failed: {e}")))?;
            bytemuck::cast_slice(&view).to_vec()
        };
        bufs.staging.unmap();
        let kernel = match (ticks, &bufs.timestamps) {
            (Some(rx), Some((_, read))) => {
                let t = matches!(rx.recv_timeout(timeout), Ok(Ok(())))
                    .then(|| read.slice(0..16).get_mapped_range().ok())
                    .flatten()
                    .map(|view| bytemuck::cast_slice::<u8, u64>(&view).to_vec());
                read.unmap();
                let period_ns = self.queue.get_timestamp_period() as f64;
                t.and_then(|t| (t[1] > t[0]).then(|| (t[1] - t[0]) as f64 * period_ns * 1e-9))
            }
            _ => None,
        };
        // Partial sums: slot d, sum i, run j at (d·SUM_COUNT + i)·jobs + j; then the maxima.
        let jobs = jobs as usize;
        let maxima = &words[dispatches * SUM_COUNT * jobs..];
        let rows = (0..jobs)
            .map(|j| {
                let mut r = [0.0f64; REDUCTION_COUNT];
                for d in 0..dispatches {
                    for i in 0..SUM_COUNT {
                        r[i] += words[(d * SUM_COUNT + i) * jobs + j] as f64;
                    }
                }
                for i in 0..MAX_COUNT {
                    r[SUM_COUNT + i] = maxima[i * jobs + j] as f64;
                }
                r
            })
            .collect();
        Ok((rows, kernel))
    }
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        let kind = if self.info.device_type == wgpu::DeviceType::Cpu {
            "CPU emulation, not GPU performance"
        } else {
            "GPU"
        };
        format!(
            "{} ({:?}, {:?}; {kind})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    fn last_kernel_seconds(&self) -> Option<f64> {
        *self.last_kernel.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn evaluate(&self, batch: &Batch) -> Result<Vec<Metrics>> {
        let mut rows = Vec::new();
        self.evaluate_into(batch, &mut rows)?;
        Ok(rows)
    }

    fn evaluate_into(&self, batch: &Batch, done: &mut Vec<Metrics>) -> Result<()> {
        done.clear();
        self.check_lost()?;
        if batch.is_empty() {
            return Ok(());
        }
        let mut slot = self.buffers.lock().unwrap_or_else(|p| p.into_inner());
        let result = self.evaluate_with(batch, &mut slot, done);
        if result.is_err() {
            // A failed or timed-out call may leave work and mappings in flight on these
            // buffers: drop them (wgpu frees them once the device is done), so the next call
            // starts on fresh ones.
            *slot = None;
        }
        result
    }
}

impl GpuEvaluator {
    fn evaluate_with(
        &self,
        batch: &Batch,
        slot: &mut Option<Buffers>,
        out: &mut Vec<Metrics>,
    ) -> Result<()> {
        let total = batch.len() as u64;
        if total > u32::MAX as u64 || batch.steps() > (1 << 23) {
            return Err(Error::Invalid(format!("{total} runs × {} steps exceeds the GPU backend's 32-bit indexing; split the batch", batch.steps())));
        }
        let wk = batch.filter().sections.map(|b| {
            let s = DeltaBiquad::from_biquad(&b, batch.settings().dt);
            GpuBiquad {
                d: s.d as f32,
                g0: s.g0 as f32,
                g1: s.g1 as f32,
                alpha0: s.alpha0 as f32,
                alpha1: s.alpha1 as f32,
                t: s.t as f32,
                ..Default::default()
            }
        });
        let params: Vec<f32> = batch
            .designs()
            .iter()
            .flat_map(|d| d.values.map(|v| v as f32))
            .collect();
        let road_words: u64 = batch.roads().iter().map(|r| r.z.len() as u64).sum();
        let max_binding = self.limits.max_storage_buffer_binding_size;
        for (what, bytes) in [
            ("road profiles", road_words * 4),
            ("design parameters", params.len() as u64 * 4),
        ] {
            if bytes > max_binding {
                return Err(Error::Gpu(format!("{what} need {bytes} bytes, more than the device's {max_binding}-byte binding limit")));
            }
        }
        let slots = batch.steps().div_ceil(STEPS_PER_DISPATCH as usize) as u64;
        let chunk = self.max_chunk_jobs(slots).min(total);
        self.ensure_buffers(
            slot,
            chunk,
            slots,
            batch.designs().len() as u64,
            batch.scenarios().len() as u64,
            road_words,
        );
        let bufs = slot.as_mut().expect("buffers were just made");
        // The roads: uploaded only when this batch's set is not the one already there.
        let fresh = !matches!(&bufs.uploaded_roads, Some((set, _)) if Arc::ptr_eq(set, batch.roads_shared()));
        if fresh {
            let mut road: Vec<f32> = Vec::with_capacity(road_words as usize);
            let mut offsets = Vec::new();
            for r in batch.roads().iter() {
                offsets.push(road.len() as u32);
                road.extend(r.z.iter().map(|&z| z as f32));
            }
            self.queue
                .write_buffer(&bufs.road_buf, 0, bytemuck::cast_slice(&road));
            bufs.uploaded_roads = Some((Arc::clone(batch.roads_shared()), offsets));
            self.road_uploads
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        let offsets = &bufs.uploaded_roads.as_ref().expect("uploaded above").1;
        let scenarios: Vec<ScenarioGpu> = (0..batch.scenarios().len())
            .map(|s| {
                let (adv_hi, adv_lo) = split_advance(batch.half_step_advance(s));
                let r = batch.scenario_roads()[s];
                ScenarioGpu {
                    adv_hi,
                    adv_lo,
                    road_offset: offsets[r],
                    road_last: (batch.roads()[r].z.len() - 1) as u32,
                }
            })
            .collect();
        self.queue
            .write_buffer(&bufs.params, 0, bytemuck::cast_slice(&params));
        self.queue
            .write_buffer(&bufs.scenario, 0, bytemuck::cast_slice(&scenarios));
        // Generous: 60 s plus 1 µs per 100 run-steps (lavapipe manages ~1e7 run-steps/s).
        let timeout = self.tuning().timeout.unwrap_or_else(|| {
            Duration::from_secs_f64(60.0 + chunk as f64 * batch.steps() as f64 * 1e-6)
        });
        let bufs = &*bufs;
        out.reserve(total as usize);
        let mut kernel_total = Some(0.0);
        let mut offset = 0;
        while offset < total {
            let jobs = chunk.min(total - offset);
            if self.tuning().fail_at_chunk == Some((offset / chunk) as usize) {
                return Err(Error::Gpu(format!(
                    "chunk {} failed on purpose (a test's Tuning::fail_at_chunk)",
                    offset / chunk + 1
                )));
            }
            // The rows of the chunks before a failure stay in `out`.
            let (red, kernel) = self.run_chunk(bufs, batch, offset, jobs, wk, timeout)?;
            kernel_total = kernel_total.zip(kernel).map(|(a, b)| a + b);
            for r in &red {
                out.push(Metrics::from_reductions(
                    r,
                    batch.steps(),
                    batch.settings().dt,
                    &batch.settings().limits,
                ));
            }
            offset += jobs;
        }
        *self.last_kernel.lock().unwrap_or_else(|p| p.into_inner()) = kernel_total;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advance_split_is_exact_in_f32_products() {
        for adv in [2.2222222222, 0.6944444, 3.3333333333, 1e-3, 77.7] {
            let (hi, lo) = split_advance(adv);
            assert!(((hi as f64 + lo as f64) - adv).abs() < adv * 1e-9);
            // The shader's two partial products at the largest m it accepts (2²⁴ − 1).
            let m: u32 = (1 << 24) - 1;
            let (m_hi, m_lo) = ((m >> 12) as f32, (m & 4095) as f32);
            assert_eq!(
                (m_hi * (hi * 4096.0)) as f64,
                m_hi as f64 * hi as f64 * 4096.0,
                "adv {adv}"
            );
            assert_eq!((m_lo * hi) as f64, m_lo as f64 * hi as f64, "adv {adv}");
        }
    }
}
