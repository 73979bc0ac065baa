// ridepop GPU kernel: one invocation integrates one (design, scenario) run with RK4 and
// reduces its metrics on the fly. The equations are the WGSL copy of src/equations/mod.rs
// (`accelerations`, `rk4_step`, `DeltaForm`, `Reductions::push`): same coordinates (x_us
// absolute, element deflections above it, absolute velocities), same order, and the RK4
// rates summed as each stage is computed.
//
// Every index comes from the Rust side, which prepends (src/eval/gpu.rs, shader_prelude):
// WORKGROUP_SIZE, DOF, SECTIONS, PARAM_COUNT and a P_<NAME> slot per parameter (model.rs), the
// body indices B_UNSPRUNG, B_SPRUNG, B_SEAT, B_UPPER_TORSO, B_HEAD (model::body),
// SUM_COUNT, MAX_COUNT and an R_<NAME> slot per reduction (metrics.rs), and the state-word
// offsets W_POS, W_VEL, W_WK_HEAD, W_WK_SPRUNG, W_MAX, STATE_WORDS. tests/gpu.rs fails if this
// file writes a literal index into params, state, partials or a W_k array.
//
// A run is split over dispatches of at most `steps_per_dispatch` steps; the state, the W_k
// filter states and the running maxima live in `state` between dispatches, the step reached
// in `progress`, so no single dispatch runs long enough to trip a driver watchdog. Each
// dispatch sums its own steps from zero in f32 and writes those partial sums to `partials`
// (slot = dispatch index); the host adds the slots in f64, so no long sum runs in f32 and no
// compensation trick is left for a compiler to reassociate away.

// One W_k section in delta-operator form (weighting.rs DeltaBiquad: the direct forms lose
// W_k's 0.4 Hz corner in f32).
struct Biquad {
    d: f32,
    g0: f32,
    g1: f32,
    alpha0: f32,
    alpha1: f32,
    t: f32,
    pad0: f32,
    pad1: f32,
}

struct RunConstants {
    wk: array<Biquad, SECTIONS>,
    steps: u32,
    steps_per_dispatch: u32,
    jobs: u32,
    n_scenarios: u32,
    row_stride: u32,
    job_offset: u32,
    dt: f32,
    pad0: f32,
}

// Road advance per half step in grid units, split so that `m * adv_hi` is exact in f32.
struct ScenarioGpu {
    adv_hi: f32,
    adv_lo: f32,
    road_offset: u32,
    road_last: u32,
}

@group(0) @binding(0) var<uniform> rc: RunConstants;
@group(0) @binding(1) var<storage, read> params: array<f32>;
@group(0) @binding(2) var<storage, read> scenarios: array<ScenarioGpu>;
@group(0) @binding(3) var<storage, read> road: array<f32>;
@group(0) @binding(4) var<storage, read_write> state: array<f32>;
@group(0) @binding(5) var<storage, read_write> progress: array<u32>;
@group(0) @binding(6) var<storage, read_write> partials: array<f32>;

struct Model {
    inv_m: array<f32, DOF>,
    k: array<f32, DOF>,
    c: array<f32, DOF>,
    k_tnl: f32,
    k_snl: f32,
}

struct Rates {
    dp: array<f32, DOF>,
    a: array<f32, DOF>,
}

// Road height (m) at half step m: grid position m·adv, linear interpolation. The position is
// formed without rounding its integer part: with m = m_hi·4096 + m_lo and adv_hi carrying 12
// significant bits, m_hi·(4096·adv_hi) and m_lo·adv_hi are exact f32 products for m < 2²⁴,
// so only the small m·adv_lo term rounds (gpu.rs split_advance).
fn road_at(sc: ScenarioGpu, m: u32) -> f32 {
    let a = f32(m >> 12u) * (sc.adv_hi * 4096.0);
    let b = f32(m & 4095u) * sc.adv_hi;
    let ia = floor(a);
    let ib = floor(b);
    var frac = (a - ia) + (b - ib) + f32(m) * sc.adv_lo;
    let carry = floor(frac);
    frac = frac - carry;
    // The index in integers: ia and ib are exact f32 integers (the products are exact), so
    // their sum is formed without rounding even past 2^24.
    var i = u32(max(i32(ia) + i32(ib) + i32(carry), 0));
    if (i >= sc.road_last) {
        i = sc.road_last - 1u;
        frac = 1.0;
    }
    let z0 = road[sc.road_offset + i];
    let z1 = road[sc.road_offset + i + 1u];
    return z0 + frac * (z1 - z0);
}

// equations::accelerations (m/s²) with the position rates.
fn derivatives(md: Model, p: array<f32, DOF>, v: array<f32, DOF>, zr: f32) -> Rates {
    var r: Rates;
    let d_t = p[0] - zr;
    let d_s = p[1];
    // In Horner form, as the CPU kernels evaluate them (equations::net_forces).
    let f_tyre = (md.k_tnl * d_t - md.k[0]) * d_t;
    let f_susp = (md.k_snl * d_s * d_s + md.k[1]) * d_s + md.c[1] * (v[1] - v[0]);
    // Element forces above the sprung mass: f[i] acts between bodies i − 1 and i.
    var f: array<f32, DOF>;
    for (var i = 2u; i < DOF; i++) {
        f[i] = md.c[i] * (v[i] - v[i - 1u]) + md.k[i] * p[i];
    }
    r.a[0] = (f_tyre + f_susp) * md.inv_m[0];
    r.a[1] = (f[2] - f_susp) * md.inv_m[1];
    for (var i = 2u; i < DOF - 1u; i++) {
        r.a[i] = (f[i + 1u] - f[i]) * md.inv_m[i];
    }
    r.a[DOF - 1u] = -f[DOF - 1u] * md.inv_m[DOF - 1u];
    r.dp[0] = v[0];
    for (var i = 1u; i < DOF; i++) {
        r.dp[i] = v[i] - v[i - 1u];
    }
    return r;
}

// One W_k cascade step (equations::DeltaForm), section by section; z holds ξ1, ξ2 of each.
fn weight(z: ptr<function, array<f32, 2 * SECTIONS>>, x: f32) -> f32 {
    var u = x;
    for (var s = 0u; s < SECTIONS; s++) {
        let b = rc.wk[s];
        let x1 = (*z)[2u * s];
        let x2 = (*z)[2u * s + 1u];
        let y = b.g1 * x2 + (b.g0 * x1 + b.d * u);
        (*z)[2u * s] = b.t * x2 + x1;
        (*z)[2u * s + 1u] = b.t * (u - b.alpha0 * x1 - b.alpha1 * x2) + x2;
        u = y;
    }
    return u;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn simulate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let job = gid.y * rc.row_stride + gid.x;
    if (job >= rc.jobs) {
        return;
    }
    let n_start = progress[job];
    if (n_start >= rc.steps) {
        return;
    }
    let n_end = min(n_start + rc.steps_per_dispatch, rc.steps);
    let global = rc.job_offset + job;
    let design = global / rc.n_scenarios;
    let sc = scenarios[global % rc.n_scenarios];

    // Parameters by their slots in model.rs's PARAM_NAMES.
    let base = design * PARAM_COUNT;
    var md: Model;
    md.inv_m[0] = 1.0 / params[base + P_M_US];
    md.inv_m[1] = 1.0 / params[base + P_M_S];
    md.inv_m[2] = 1.0 / params[base + P_M_F];
    md.inv_m[3] = 1.0 / params[base + P_M_C];
    md.inv_m[4] = 1.0 / params[base + P_M_TP];
    md.inv_m[5] = 1.0 / params[base + P_M_LT];
    md.inv_m[6] = 1.0 / params[base + P_M_UT];
    md.inv_m[7] = 1.0 / params[base + P_M_H];
    md.k[0] = params[base + P_K_T];
    md.k[1] = params[base + P_K_S];
    md.k[2] = params[base + P_K_F];
    md.k[3] = params[base + P_K_C];
    md.k[4] = params[base + P_K_TP];
    md.k[5] = params[base + P_K_LT];
    md.k[6] = params[base + P_K_UT];
    md.k[7] = params[base + P_K_H];
    md.c[0] = 0.0;
    md.c[1] = params[base + P_C_S];
    md.c[2] = params[base + P_C_F];
    md.c[3] = params[base + P_C_C];
    md.c[4] = params[base + P_C_TP];
    md.c[5] = params[base + P_C_LT];
    md.c[6] = params[base + P_C_UT];
    md.c[7] = params[base + P_C_H];
    md.k_tnl = params[base + P_K_TNL];
    md.k_snl = params[base + P_K_SNL];

    var p: array<f32, DOF>;
    var v: array<f32, DOF>;
    var wk_head: array<f32, 2 * SECTIONS>;
    var wk_sprung: array<f32, 2 * SECTIONS>;
    var sum: array<f32, SUM_COUNT>;
    var mx: array<f32, MAX_COUNT>;
    let stride = rc.jobs;
    if (n_start == 0u) {
        // At rest on the road: every displacement equals z(0) (SPEC §3).
        p[0] = road_at(sc, 0u);
    } else {
        for (var i = 0u; i < DOF; i++) {
            p[i] = state[(W_POS + i) * stride + job];
            v[i] = state[(W_VEL + i) * stride + job];
        }
        for (var i = 0u; i < 2u * SECTIONS; i++) {
            wk_head[i] = state[(W_WK_HEAD + i) * stride + job];
            wk_sprung[i] = state[(W_WK_SPRUNG + i) * stride + job];
        }
        for (var i = 0u; i < MAX_COUNT; i++) {
            mx[i] = state[(W_MAX + i) * stride + job];
        }
    }

    let dt = rc.dt;
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    var z0 = road_at(sc, 2u * n_start);
    for (var n = n_start; n < n_end; n++) {
        let z_half = road_at(sc, 2u * n + 1u);
        let z1 = road_at(sc, 2u * n + 2u);

        // equations::rk4_step; sample n is the k1 stage and the state at t_n.
        let k1 = derivatives(md, p, v, z0);
        let a_wh = weight(&wk_head, k1.a[B_HEAD]);
        let a_ws = weight(&wk_sprung, k1.a[B_SPRUNG]);
        let awh2 = a_wh * a_wh;
        let susp = p[B_SPRUNG];
        let tyre = p[B_UNSPRUNG] - z0;
        let seat = k1.a[B_SEAT];
        sum[R_SUM_AWH2] += awh2;
        sum[R_SUM_AWH4] += awh2 * awh2;
        sum[R_SUM_AH2] += k1.a[B_HEAD] * k1.a[B_HEAD];
        sum[R_SUM_AUT2] += k1.a[B_UPPER_TORSO] * k1.a[B_UPPER_TORSO];
        sum[R_SUM_ASEAT2] += seat * seat;
        sum[R_SUM_SUSP2] += susp * susp;
        sum[R_SUM_TYRE2] += tyre * tyre;
        sum[R_SUM_AWS2] += a_ws * a_ws;
        // max() may drop a NaN; the sums keep it, and the host refuses a run whose sums are
        // not finite (Metrics::from_reductions), as for every backend.
        mx[R_MAX_AWH - SUM_COUNT] = max(mx[R_MAX_AWH - SUM_COUNT], abs(a_wh));
        mx[R_MAX_ASEAT - SUM_COUNT] = max(mx[R_MAX_ASEAT - SUM_COUNT], abs(seat));
        mx[R_MAX_SUSP - SUM_COUNT] = max(mx[R_MAX_SUSP - SUM_COUNT], abs(susp));
        mx[R_MAX_TYRE - SUM_COUNT] = max(mx[R_MAX_TYRE - SUM_COUNT], abs(tyre));

        // The rates' sum k1 + 2·k2 + 2·k3 (+ k4 at the end), accumulated stage by stage.
        var sp = k1.dp;
        var sv = k1.a;
        var p2: array<f32, DOF>;
        var v2: array<f32, DOF>;
        for (var i = 0u; i < DOF; i++) {
            p2[i] = half * k1.dp[i] + p[i];
            v2[i] = half * k1.a[i] + v[i];
        }
        for (var stage = 0u; stage < 2u; stage++) {
            let k = derivatives(md, p2, v2, z_half);
            let ahead = select(half, dt, stage == 1u);
            for (var i = 0u; i < DOF; i++) {
                sp[i] = 2.0 * k.dp[i] + sp[i];
                sv[i] = 2.0 * k.a[i] + sv[i];
                p2[i] = ahead * k.dp[i] + p[i];
                v2[i] = ahead * k.a[i] + v[i];
            }
        }
        let k4 = derivatives(md, p2, v2, z1);
        for (var i = 0u; i < DOF; i++) {
            p[i] = sixth * (sp[i] + k4.dp[i]) + p[i];
            v[i] = sixth * (sv[i] + k4.a[i]) + v[i];
        }
        z0 = z1;
    }

    progress[job] = n_end;
    for (var i = 0u; i < DOF; i++) {
        state[(W_POS + i) * stride + job] = p[i];
        state[(W_VEL + i) * stride + job] = v[i];
    }
    for (var i = 0u; i < 2u * SECTIONS; i++) {
        state[(W_WK_HEAD + i) * stride + job] = wk_head[i];
        state[(W_WK_SPRUNG + i) * stride + job] = wk_sprung[i];
    }
    for (var i = 0u; i < MAX_COUNT; i++) {
        state[(W_MAX + i) * stride + job] = mx[i];
    }
    // This dispatch's sums, in its slot; the host adds the slots in f64.
    let slot = n_start / rc.steps_per_dispatch;
    for (var i = 0u; i < SUM_COUNT; i++) {
        partials[(slot * SUM_COUNT + i) * stride + job] = sum[i];
    }
}
