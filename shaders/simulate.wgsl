// ridepop GPU kernel: one invocation integrates one (design, scenario) run with RK4 and
// reduces its metrics on the fly. The equations are the twins of `derivatives` and
// `rk4_step` in src/model.rs (and the lane kernel in src/eval/cpu.rs): same coordinates
// (x_us absolute, element deflections above it, absolute velocities), same order.
//
// The Rust side prepends: WORKGROUP_SIZE, PARAM_COUNT, REDUCTION_COUNT, STATE_WORDS.
// A run is split over dispatches of at most `steps_per_dispatch` steps; the state, the W_k
// filter states and the accumulators live in `state` between dispatches, the step reached in
// `progress`, so no single dispatch runs long enough to trip a driver watchdog.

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
    wk: array<Biquad, 4>,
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
@group(0) @binding(6) var<storage, read_write> reductions: array<f32>;

// State word offsets (times rc.jobs: the buffer is structure-of-arrays across jobs).
const W_POS: u32 = 0u;
const W_VEL: u32 = 8u;
const W_WK_HEAD: u32 = 16u;
const W_WK_SPRUNG: u32 = 24u;
const W_SUM: u32 = 32u;
const W_COMP: u32 = 40u;
const W_MAX: u32 = 48u;

struct Model {
    inv_m: array<f32, 8>,
    k: array<f32, 8>,
    c: array<f32, 8>,
    k_tnl: f32,
    k_snl: f32,
}

struct Rates {
    dp: array<f32, 8>,
    a: array<f32, 8>,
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
    var i = u32(max(f32(i32(ia) + i32(ib)) + carry, 0.0));
    if (i >= sc.road_last) {
        i = sc.road_last - 1u;
        frac = 1.0;
    }
    let z0 = road[sc.road_offset + i];
    let z1 = road[sc.road_offset + i + 1u];
    return z0 + frac * (z1 - z0);
}

// Twin of model::derivatives: accelerations (m/s²) and position rates.
fn derivatives(md: Model, p: array<f32, 8>, v: array<f32, 8>, zr: f32) -> Rates {
    var r: Rates;
    let d_t = p[0] - zr;
    let d_s = p[1];
    let f_tyre = -md.k[0] * d_t + md.k_tnl * d_t * d_t;
    let f_susp = md.k[1] * d_s + md.c[1] * (v[1] - v[0]) + md.k_snl * d_s * d_s * d_s;
    let f2 = md.k[2] * p[2] + md.c[2] * (v[2] - v[1]);
    let f3 = md.k[3] * p[3] + md.c[3] * (v[3] - v[2]);
    let f4 = md.k[4] * p[4] + md.c[4] * (v[4] - v[3]);
    let f5 = md.k[5] * p[5] + md.c[5] * (v[5] - v[4]);
    let f6 = md.k[6] * p[6] + md.c[6] * (v[6] - v[5]);
    let f7 = md.k[7] * p[7] + md.c[7] * (v[7] - v[6]);
    r.a[0] = (f_tyre + f_susp) * md.inv_m[0];
    r.a[1] = (f2 - f_susp) * md.inv_m[1];
    r.a[2] = (f3 - f2) * md.inv_m[2];
    r.a[3] = (f4 - f3) * md.inv_m[3];
    r.a[4] = (f5 - f4) * md.inv_m[4];
    r.a[5] = (f6 - f5) * md.inv_m[5];
    r.a[6] = (f7 - f6) * md.inv_m[6];
    r.a[7] = -f7 * md.inv_m[7];
    r.dp[0] = v[0];
    r.dp[1] = v[1] - v[0];
    r.dp[2] = v[2] - v[1];
    r.dp[3] = v[3] - v[2];
    r.dp[4] = v[4] - v[3];
    r.dp[5] = v[5] - v[4];
    r.dp[6] = v[6] - v[5];
    r.dp[7] = v[7] - v[6];
    return r;
}

// One W_k cascade step, as DeltaBiquad::push_f32 section by section.
fn weight(z: ptr<function, array<f32, 8>>, x: f32) -> f32 {
    var u = x;
    for (var s = 0u; s < 4u; s++) {
        let b = rc.wk[s];
        let x1 = (*z)[2u * s];
        let x2 = (*z)[2u * s + 1u];
        let y = b.d * u + b.g0 * x1 + b.g1 * x2;
        (*z)[2u * s] = x1 + b.t * x2;
        (*z)[2u * s + 1u] = x2 + b.t * (u - b.alpha0 * x1 - b.alpha1 * x2);
        u = y;
    }
    return u;
}

// Kahan-compensated add: 120 000 samples in f32 lose no accuracy.
fn kahan_add(sum: ptr<function, array<f32, 8>>, comp: ptr<function, array<f32, 8>>, i: u32, x: f32) {
    let y = x - (*comp)[i];
    let t = (*sum)[i] + y;
    (*comp)[i] = (t - (*sum)[i]) - y;
    (*sum)[i] = t;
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

    // Parameters in model.rs's PARAM_NAMES order.
    let base = design * PARAM_COUNT;
    var md: Model;
    for (var i = 0u; i < 8u; i++) {
        md.inv_m[i] = 1.0 / params[base + i];
    }
    md.k[0] = params[base + 8u];
    md.k_tnl = params[base + 9u];
    md.k[1] = params[base + 10u];
    md.k_snl = params[base + 11u];
    md.c[0] = 0.0;
    md.c[1] = params[base + 12u];
    for (var i = 2u; i < 8u; i++) {
        md.k[i] = params[base + 13u + 2u * (i - 2u)];
        md.c[i] = params[base + 14u + 2u * (i - 2u)];
    }

    var p: array<f32, 8>;
    var v: array<f32, 8>;
    var wk_head: array<f32, 8>;
    var wk_sprung: array<f32, 8>;
    var sum: array<f32, 8>;
    var comp: array<f32, 8>;
    var mx: array<f32, 4>;
    let stride = rc.jobs;
    if (n_start == 0u) {
        // At rest on the road: every displacement equals z(0) (SPEC §3).
        p[0] = road_at(sc, 0u);
    } else {
        for (var i = 0u; i < 8u; i++) {
            p[i] = state[(W_POS + i) * stride + job];
            v[i] = state[(W_VEL + i) * stride + job];
            wk_head[i] = state[(W_WK_HEAD + i) * stride + job];
            wk_sprung[i] = state[(W_WK_SPRUNG + i) * stride + job];
            sum[i] = state[(W_SUM + i) * stride + job];
            comp[i] = state[(W_COMP + i) * stride + job];
        }
        for (var i = 0u; i < 4u; i++) {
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

        // Twin of model::rk4_step; sample n is the k1 stage and the state at t_n.
        let k1 = derivatives(md, p, v, z0);
        let a_wh = weight(&wk_head, k1.a[7]);
        let a_ws = weight(&wk_sprung, k1.a[1]);
        let awh2 = a_wh * a_wh;
        let susp = p[1];
        let tyre = p[0] - z0;
        let seat = k1.a[3];
        kahan_add(&sum, &comp, 0u, awh2);
        kahan_add(&sum, &comp, 1u, awh2 * awh2);
        kahan_add(&sum, &comp, 2u, k1.a[7] * k1.a[7]);
        kahan_add(&sum, &comp, 3u, k1.a[6] * k1.a[6]);
        kahan_add(&sum, &comp, 4u, seat * seat);
        kahan_add(&sum, &comp, 5u, susp * susp);
        kahan_add(&sum, &comp, 6u, tyre * tyre);
        kahan_add(&sum, &comp, 7u, a_ws * a_ws);
        mx[0] = max(mx[0], abs(a_wh));
        mx[1] = max(mx[1], abs(seat));
        mx[2] = max(mx[2], abs(susp));
        mx[3] = max(mx[3], abs(tyre));

        var p2: array<f32, 8>;
        var v2: array<f32, 8>;
        for (var i = 0u; i < 8u; i++) {
            p2[i] = p[i] + half * k1.dp[i];
            v2[i] = v[i] + half * k1.a[i];
        }
        let k2 = derivatives(md, p2, v2, z_half);
        for (var i = 0u; i < 8u; i++) {
            p2[i] = p[i] + half * k2.dp[i];
            v2[i] = v[i] + half * k2.a[i];
        }
        let k3 = derivatives(md, p2, v2, z_half);
        for (var i = 0u; i < 8u; i++) {
            p2[i] = p[i] + dt * k3.dp[i];
            v2[i] = v[i] + dt * k3.a[i];
        }
        let k4 = derivatives(md, p2, v2, z1);
        for (var i = 0u; i < 8u; i++) {
            p[i] = p[i] + sixth * (k1.dp[i] + 2.0 * k2.dp[i] + 2.0 * k3.dp[i] + k4.dp[i]);
            v[i] = v[i] + sixth * (k1.a[i] + 2.0 * k2.a[i] + 2.0 * k3.a[i] + k4.a[i]);
        }
        z0 = z1;
    }

    progress[job] = n_end;
    if (n_end < rc.steps) {
        for (var i = 0u; i < 8u; i++) {
            state[(W_POS + i) * stride + job] = p[i];
            state[(W_VEL + i) * stride + job] = v[i];
            state[(W_WK_HEAD + i) * stride + job] = wk_head[i];
            state[(W_WK_SPRUNG + i) * stride + job] = wk_sprung[i];
            state[(W_SUM + i) * stride + job] = sum[i];
            state[(W_COMP + i) * stride + job] = comp[i];
        }
        for (var i = 0u; i < 4u; i++) {
            state[(W_MAX + i) * stride + job] = mx[i];
        }
        return;
    }
    // Finished: the reductions, in metrics.rs's order. The host finishes them in f64 and
    // flags a run whose sums are not finite as blown up (max() may drop a NaN; sums keep it).
    let out = job * REDUCTION_COUNT;
    for (var i = 0u; i < 8u; i++) {
        reductions[out + i] = sum[i];
    }
    for (var i = 0u; i < 4u; i++) {
        reductions[out + 8u + i] = mx[i];
    }
}
