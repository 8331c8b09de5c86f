//! The Monte-Carlo scenario distribution (`[verify.distribution]`) and its samples.
//! Sample `i` is drawn from ChaCha8 keyed by the seed, on stream `i`, so it is the same for
//! every controller, thread count and shard.

use crate::cmaes::{normal, uniform};
use crate::disturbance::{DisturbanceSpec, Signal};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rled_synth::error::{SynthError, non_negative, positive};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// A family of per-joint disturbance signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// One sinusoid: log-uniform frequency, uniform phase.
    Sinusoid,
    /// 2–5 sinusoids with random amplitudes, frequencies and phases.
    MultiSine,
    /// Band-limited noise: 16 equal-amplitude random-phase sines on a grid up to a
    /// log-uniform bandwidth.
    Noise,
    /// 1–3 steps or pulses at uniform times, log-uniform widths, random levels.
    Pulses,
    /// A linear chirp between two log-uniform frequencies over the horizon.
    Chirp,
    /// 4–64 uniform segments with uniform random values.
    PiecewiseConstant,
    /// Two sinusoids at `1/ts − f` and `1/ts + f`, `f` log-uniform up to the Nyquist
    /// frequency `1/(2 ts)`, random amplitudes and phases: at the sample instants both
    /// read as a sinusoid at `f`, which the controller answers while the plant feels the
    /// fast components (docs/method.md, "The disturbance class").
    Aliased,
}

impl Family {
    /// All families.
    pub const ALL: [Family; 7] = [
        Family::Sinusoid,
        Family::MultiSine,
        Family::Noise,
        Family::Pulses,
        Family::Chirp,
        Family::PiecewiseConstant,
        Family::Aliased,
    ];
}

/// `[verify.distribution]`: what a Monte-Carlo sample is drawn from. Defaults: the
/// paper's payload range and a spread of disturbance energies around the paper's (65),
/// whose energy over 10 s is ≈ 5.05 N²m²s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Distribution {
    /// Smallest payload, kg (uniform).
    pub payload_min: f64,
    /// Largest payload, kg (the paper's 250 g).
    pub payload_max: f64,
    /// The families a joint's signal is drawn from (uniformly).
    pub families: Vec<Family>,
    /// Smallest energy `∫₀^H ‖w‖² dt`, N²·m²·s (log-uniform).
    pub energy_min: f64,
    /// Largest energy, N²·m²·s (four times the paper's (65) over 10 s).
    pub energy_max: f64,
    /// Time during which `w` acts, s (the paper's 10 s run).
    pub horizon: f64,
    /// Zero-disturbance tail after `horizon`, s, so the response's energy after `w` stops counts.
    pub tail: f64,
    /// Lowest frequency of the oscillating families, Hz.
    pub frequency_min_hz: f64,
    /// Highest frequency, Hz. Unset: `2 / simulation.ts`, twice the sampling frequency, so
    /// that the class reaches past Nyquist and aliasing about `1/ts` is exercised
    /// ([`Distribution::band`]). A value below `1/ts` narrows the class, and the reports say
    /// the verdict holds for that band only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_max_hz: Option<f64>,
    /// Relative tolerances of the real motors' constants about `[plant.motors]` (or
    /// `[motors]`): each sample draws one deviation per constant, uniform in `±tolerance`,
    /// for every motor. All 0: the motors are as specified.
    #[serde(skip_serializing_if = "MotorTolerance::is_zero")]
    pub motors: MotorTolerance,
    /// Largest Coulomb friction per joint, N·m, that the controller does not know: each
    /// sample draws `u` uniform in `[0, 1]` and adds `u · coulomb_max` to `[plant] coulomb`
    /// (with its `coulomb_velocity`). `None`: none drawn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coulomb_max: Option<Vec<f64>>,
}

/// `[verify.distribution.motors]`: relative tolerances, each in `[0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MotorTolerance {
    /// Of the armature resistance `R` (winding temperature: ±0.2 over ±50 K for copper).
    pub resistance: f64,
    /// Of the inductance `L`.
    pub inductance: f64,
    /// Of the back-EMF constant `K_e`.
    pub back_emf: f64,
    /// Of the torque constant `K_N`.
    pub torque_constant: f64,
}

impl MotorTolerance {
    /// `[R, L, K_e, K_N]`.
    pub fn as_array(&self) -> [f64; 4] {
        [
            self.resistance,
            self.inductance,
            self.back_emf,
            self.torque_constant,
        ]
    }

    fn is_zero(&self) -> bool {
        self.as_array() == [0.0; 4]
    }
}

/// How one run's plant departs from the scenario's, within the distribution's tolerances:
/// relative deviations of `[R, L, K_e, K_N]` (the real constant is `(1 + δ)` times the
/// scenario's, for every motor) and the drawn share `u ∈ [0, 1]` of `coulomb_max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Deviation {
    /// `[δR, δL, δK_e, δK_N]`.
    pub motors: [f64; 4],
    /// `u`: the Coulomb level is `u · coulomb_max` on top of `[plant] coulomb`.
    pub coulomb: f64,
}

impl Deviation {
    /// No deviation.
    pub fn is_zero(&self) -> bool {
        *self == Deviation::default()
    }

    /// The nonzero deviations as text, e.g. `R -20 %, K_N +5 %, Coulomb 100 %`.
    pub fn describe(&self) -> String {
        let mut parts: Vec<String> = ["R", "L", "K_e", "K_N"]
            .iter()
            .zip(self.motors)
            .filter(|(_, d)| *d != 0.0)
            .map(|(n, d)| format!("{n} {:+} %", d * 100.0))
            .collect();
        if self.coulomb != 0.0 {
            parts.push(format!("Coulomb {} % of coulomb_max", self.coulomb * 100.0));
        }
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(", ")
        }
    }

    /// The motors `m` with the deviations applied.
    pub fn motors<const N: usize>(&self, m: &rled_synth::Motors<N>) -> rled_synth::Motors<N> {
        let [r, l, ke, kn] = self.motors;
        let scale = |v: &rled_synth::Vector<N>, d: f64| v * (1.0 + d);
        rled_synth::Motors {
            inductance: scale(&m.inductance, l),
            resistance: scale(&m.resistance, r),
            back_emf: scale(&m.back_emf, ke),
            torque_constant: scale(&m.torque_constant, kn),
        }
    }
}

impl Default for Distribution {
    fn default() -> Self {
        Self {
            payload_min: 0.0,
            payload_max: rled_synth::paper::PAYLOAD_MAX,
            families: Family::ALL.to_vec(),
            energy_min: 0.02,
            energy_max: 20.0,
            horizon: 10.0,
            tail: 2.0,
            frequency_min_hz: 0.05,
            frequency_max_hz: None,
            motors: MotorTolerance::default(),
            coulomb_max: None,
        }
    }
}

impl Distribution {
    /// Check the distribution; `arm_payload_max` bounds the payload range.
    pub fn validate(&self, arm_payload_max: f64) -> Result<(), SynthError> {
        let f = "verify.distribution";
        non_negative(&format!("{f}.payload_min"), self.payload_min)?;
        non_negative(&format!("{f}.payload_max"), self.payload_max)?;
        if self.payload_max < self.payload_min {
            return Err(SynthError::new(
                format!("{f}.payload_max"),
                self.payload_max,
                format!("must be >= payload_min = {}", self.payload_min),
            ));
        }
        if self.payload_max > arm_payload_max {
            return Err(SynthError::new(
                format!("{f}.payload_max"),
                self.payload_max,
                format!("must not exceed arm.payload_max = {arm_payload_max} kg"),
            ));
        }
        if self.families.is_empty() {
            return Err(SynthError::new(
                format!("{f}.families"),
                "[]",
                "the distribution is empty: list at least one family",
            ));
        }
        positive(&format!("{f}.energy_min"), self.energy_min)?;
        positive(&format!("{f}.energy_max"), self.energy_max)?;
        if self.energy_max < self.energy_min {
            return Err(SynthError::new(
                format!("{f}.energy_max"),
                self.energy_max,
                format!("must be >= energy_min = {}", self.energy_min),
            ));
        }
        positive(&format!("{f}.horizon"), self.horizon)?;
        non_negative(&format!("{f}.tail"), self.tail)?;
        positive(&format!("{f}.frequency_min_hz"), self.frequency_min_hz)?;
        if let Some(top) = self.frequency_max_hz {
            positive(&format!("{f}.frequency_max_hz"), top)?;
            if top < self.frequency_min_hz {
                return Err(SynthError::new(
                    format!("{f}.frequency_max_hz"),
                    top,
                    format!("must be >= frequency_min_hz = {}", self.frequency_min_hz),
                ));
            }
        }
        let t = &self.motors;
        for (key, x) in [
            ("resistance", t.resistance),
            ("inductance", t.inductance),
            ("back_emf", t.back_emf),
            ("torque_constant", t.torque_constant),
        ] {
            let field = format!("{f}.motors.{key}");
            non_negative(&field, x)?;
            if x >= 1.0 {
                return Err(SynthError::new(
                    field,
                    x,
                    "must be < 1 (a relative tolerance: the constant must stay positive)",
                ));
            }
        }
        if let Some(c) = &self.coulomb_max {
            for (i, &x) in c.iter().enumerate() {
                non_negative(&format!("{f}.coulomb_max[{i}]"), x)?;
            }
        }
        Ok(())
    }

    /// Whether a sample's plant can depart from the scenario's (motor tolerances or
    /// Coulomb friction drawn).
    pub fn varies_plant(&self) -> bool {
        !self.motors.is_zero() || self.coulomb_max.is_some()
    }

    /// The corners of the deviation box: every combination of `±tolerance` for the
    /// constants with a tolerance and `u ∈ {0, 1}` with `coulomb_max`; only the zero
    /// deviation when the plant does not vary.
    pub fn deviation_vertices(&self) -> Vec<Deviation> {
        let tol = self.motors.as_array();
        let mut out = vec![Deviation::default()];
        for k in 0..4 {
            if tol[k] > 0.0 {
                out = out
                    .iter()
                    .flat_map(|d| {
                        [-tol[k], tol[k]].map(|x| {
                            let mut d = *d;
                            d.motors[k] = x;
                            d
                        })
                    })
                    .collect();
            }
        }
        if self.coulomb_max.is_some() {
            out = out
                .iter()
                .flat_map(|d| [0.0, 1.0].map(|u| Deviation { coulomb: u, ..*d }))
                .collect();
        }
        out
    }

    /// Simulated time of one sample: horizon plus tail.
    pub fn run_horizon(&self) -> f64 {
        self.horizon + self.tail
    }

    /// The band `(lowest, highest)` of the oscillating families, Hz, for a loop sampled
    /// every `ts` s: `frequency_max_hz`, or `2 / ts` where it is unset.
    pub fn band(&self, ts: f64) -> (f64, f64) {
        let top = self.frequency_max_hz.unwrap_or(2.0 / ts);
        (self.frequency_min_hz, top.max(self.frequency_min_hz))
    }

    /// Whether the band stops below the sampling frequency `1/ts`: the verdict then
    /// covers that band only.
    pub fn narrowed(&self, ts: f64) -> bool {
        self.band(ts).1 < 1.0 / ts
    }

    /// The class as the reports state it next to a verdict, e.g. `w: energy 0.02–20
    /// N²m²s, 0.05 Hz – 2 kHz, payload 0–0.25 kg`.
    pub fn describe(&self, ts: f64) -> String {
        let (lo, hi) = self.band(ts);
        let mut out = format!(
            "w: energy {}–{} N²m²s over {} s, {} – {}, payload {}–{} kg",
            self.energy_min,
            self.energy_max,
            self.horizon,
            hertz(lo),
            hertz(hi),
            self.payload_min,
            self.payload_max
        );
        if self.narrowed(ts) {
            out += &format!(
                " (narrowed below the sampling frequency {}: the verdict holds for this band only)",
                hertz(1.0 / ts)
            );
        }
        out
    }
}

/// `f` Hz as text: `0.05 Hz`, `20 Hz`, `2 kHz`.
fn hertz(f: f64) -> String {
    // Four significant digits, printed in the shortest form that reads back the same.
    let sig = |x: f64| format!("{:.3e}", x).parse::<f64>().unwrap_or(x);
    if f >= 1e3 {
        format!("{} kHz", sig(f / 1e3))
    } else {
        format!("{} Hz", sig(f))
    }
}

/// One drawn sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Its index.
    pub index: u64,
    /// The payload, kg.
    pub payload: f64,
    /// The target energy `∫₀^H ‖w‖²`, N²·m²·s.
    pub energy: f64,
    /// The family of each joint.
    pub families: Vec<Family>,
    /// The disturbance, zero after the horizon.
    pub disturbance: DisturbanceSpec,
    /// The plant's deviation (zero unless the distribution has tolerances).
    pub deviation: Deviation,
}

/// The generator of sample `index` (and of other streams of a run): ChaCha8 with key
/// `(seed, domain)` on stream `index`.
pub fn rng_for(seed: u64, domain: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&domain.to_le_bytes());
    let mut r = ChaCha8Rng::from_seed(key);
    r.set_stream(index);
    r
}

fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    libm::exp(libm::log(lo) + uniform(rng) * (libm::log(hi) - libm::log(lo)))
}

/// `∫₀^H s(t)² dt`: in closed form for sines, steps and piecewise-constant signals; for a
/// chirp by the midpoint rule on at least 4096 points and 16 per period of its highest
/// instantaneous frequency. The target energy is met to that accuracy; the simulator
/// measures the exact `‖w‖_T` of each run on its own grid.
pub fn signal_energy(s: &Signal, horizon: f64) -> f64 {
    let overlap = |a: f64, b: f64| (b.min(horizon) - a.max(0.0)).max(0.0);
    match s {
        Signal::Zero => 0.0,
        Signal::Sines {
            amplitude,
            frequency_hz,
            phase,
        } => {
            // sin A sin B = ½ [cos(A − B) − cos(A + B)], each term integrated exactly.
            let mut sum = 0.0;
            for k in 0..amplitude.len() {
                for l in 0..amplitude.len() {
                    let (wk, wl) = (TAU * frequency_hz[k], TAU * frequency_hz[l]);
                    let (pk, pl) = (phase[k], phase[l]);
                    let i = 0.5
                        * (cos_integral(wk - wl, pk - pl, horizon)
                            - cos_integral(wk + wl, pk + pl, horizon));
                    sum += amplitude[k] * amplitude[l] * i;
                }
            }
            sum.max(0.0)
        }
        Signal::Steps { times, levels } => (0..times.len())
            .map(|k| {
                let end = times.get(k + 1).copied().unwrap_or(f64::INFINITY);
                levels[k].powi(2) * overlap(times[k], end)
            })
            .sum(),
        Signal::PiecewiseConstant { segment, values } => values
            .iter()
            .enumerate()
            .map(|(k, v)| v.powi(2) * overlap(k as f64 * segment, (k + 1) as f64 * segment))
            .sum(),
        Signal::Chirp {
            f0_hz,
            f1_hz,
            sweep,
            ..
        } => {
            let top = f0_hz
                .abs()
                .max((f0_hz + (f1_hz - f0_hz) * horizon / sweep).abs());
            let m = 4096usize.max((16.0 * top * horizon).ceil().min(1e8) as usize);
            midpoint_energy(s, horizon, m)
        }
    }
}

/// `∫₀^H cos(ω t + φ) dt = H cos(φ + ωH/2) sinc(ωH/2)`, exact also as `ω → 0`.
fn cos_integral(omega: f64, phi: f64, h: f64) -> f64 {
    let x = 0.5 * omega * h;
    let sinc = if x.abs() < 1e-8 {
        1.0 - x * x / 6.0
    } else {
        libm::sin(x) / x
    };
    h * libm::cos(phi + x) * sinc
}

/// `∫₀^H s(t)² dt` by the midpoint rule on `m` points, the squares added in order.
fn midpoint_energy(s: &Signal, horizon: f64, m: usize) -> f64 {
    let dt = horizon / m as f64;
    const BLOCK: usize = 256;
    let mut sum = 0.0;
    for b in (0..m).step_by(BLOCK) {
        let n = BLOCK.min(m - b);
        let mut t = [0.0; BLOCK];
        for (i, t) in t[..n].iter_mut().enumerate() {
            *t = ((b + i) as f64 + 0.5) * dt;
        }
        let mut v = [0.0; BLOCK];
        s.values(&t[..n], &mut v[..n]);
        for x in &v[..n] {
            sum += x.powi(2);
        }
    }
    sum * dt
}

fn scale(s: &mut Signal, k: f64) {
    match s {
        Signal::Zero => {}
        Signal::Sines { amplitude, .. } => amplitude.iter_mut().for_each(|a| *a *= k),
        Signal::Steps { levels, .. } => levels.iter_mut().for_each(|a| *a *= k),
        Signal::Chirp { amplitude, .. } => *amplitude *= k,
        Signal::PiecewiseConstant { values, .. } => values.iter_mut().for_each(|a| *a *= k),
    }
}

fn shape(fam: Family, d: &Distribution, ts: f64, rng: &mut ChaCha8Rng) -> Signal {
    let ((flo, fhi), h) = (d.band(ts), d.horizon);
    match fam {
        Family::Sinusoid => Signal::Sines {
            amplitude: vec![1.0],
            frequency_hz: vec![log_uniform(rng, flo, fhi)],
            phase: vec![TAU * uniform(rng)],
        },
        Family::MultiSine => {
            let k = 2 + (uniform(rng) * 4.0) as usize;
            let mut a = Vec::new();
            let mut f = Vec::new();
            let mut p = Vec::new();
            for _ in 0..k {
                a.push(0.2 + 0.8 * uniform(rng));
                f.push(log_uniform(rng, flo, fhi));
                p.push(TAU * uniform(rng));
            }
            Signal::Sines {
                amplitude: a,
                frequency_hz: f,
                phase: p,
            }
        }
        Family::Noise => {
            let bw = log_uniform(rng, flo, fhi);
            let m = 16;
            Signal::Sines {
                amplitude: vec![1.0; m],
                frequency_hz: (1..=m).map(|k| k as f64 * bw / m as f64).collect(),
                phase: (0..m).map(|_| TAU * uniform(rng)).collect(),
            }
        }
        Family::Pulses => {
            let k = 1 + (uniform(rng) * 3.0) as usize;
            // (start, end, level); a step has no end.
            let mut ev = Vec::new();
            for _ in 0..k {
                let t0 = uniform(rng) * h;
                let level = normal(rng);
                let end = if uniform(rng) < 0.5 {
                    f64::INFINITY
                } else {
                    t0 + log_uniform(rng, 0.01 * h, 0.5 * h)
                };
                ev.push((t0, end, level));
            }
            let mut times: Vec<f64> = ev
                .iter()
                .flat_map(|e| [e.0, e.1])
                .filter(|t| *t < h)
                .collect();
            times.sort_by(f64::total_cmp);
            times.dedup();
            let levels = times
                .iter()
                .map(|&t| ev.iter().filter(|e| e.0 <= t && t < e.1).map(|e| e.2).sum())
                .collect();
            Signal::Steps { times, levels }
        }
        Family::Chirp => Signal::Chirp {
            amplitude: 1.0,
            f0_hz: log_uniform(rng, flo, fhi),
            f1_hz: log_uniform(rng, flo, fhi),
            sweep: h,
            phase: TAU * uniform(rng),
        },
        Family::PiecewiseConstant => {
            let segs = 4usize << ((uniform(rng) * 5.0) as usize);
            Signal::PiecewiseConstant {
                segment: h / segs as f64,
                values: (0..segs).map(|_| 2.0 * uniform(rng) - 1.0).collect(),
            }
        }
        Family::Aliased => {
            let fs = 1.0 / ts;
            // The offset's range keeps both components in the band; a band too narrow
            // for any pair leaves one sinusoid at the highest in-band alias, `fhi`.
            let top = (0.5 * fs).min(fhi - fs);
            let (f, phases) = (
                if top >= flo {
                    log_uniform(rng, flo, top)
                } else {
                    0.0
                },
                [TAU * uniform(rng), TAU * uniform(rng)],
            );
            let a = [0.2 + 0.8 * uniform(rng), 0.2 + 0.8 * uniform(rng)];
            if f > 0.0 {
                Signal::Sines {
                    amplitude: a.to_vec(),
                    frequency_hz: vec![fs - f, fs + f],
                    phase: phases.to_vec(),
                }
            } else {
                Signal::Sines {
                    amplitude: vec![a[0]],
                    frequency_hz: vec![fhi],
                    phase: vec![phases[0]],
                }
            }
        }
    }
}

/// Draw sample `index` for an arm with `channels` joints whose loop is sampled every
/// `ts` s (it sets the band, [`Distribution::band`], and the aliased pairs).
pub fn draw(d: &Distribution, seed: u64, index: u64, channels: usize, ts: f64) -> Sample {
    let mut rng = rng_for(seed, 0, index);
    let payload = d.payload_min + uniform(&mut rng) * (d.payload_max - d.payload_min);
    let energy = log_uniform(&mut rng, d.energy_min, d.energy_max);
    let families: Vec<Family> = (0..channels)
        .map(|_| {
            d.families
                [((uniform(&mut rng) * d.families.len() as f64) as usize).min(d.families.len() - 1)]
        })
        .collect();
    let shares: Vec<f64> = (0..channels).map(|_| uniform(&mut rng) + 1e-3).collect();
    let total: f64 = shares.iter().sum();
    let mut joints = Vec::with_capacity(channels);
    for (j, &fam) in families.iter().enumerate() {
        let mut s = shape(fam, d, ts, &mut rng);
        let e = signal_energy(&s, d.horizon);
        if e > 0.0 {
            scale(&mut s, (energy * shares[j] / total / e).sqrt());
        }
        joints.push(s);
    }
    // Drawn last, so that a distribution without tolerances draws what it always did.
    let mut deviation = Deviation::default();
    for (k, &tol) in d.motors.as_array().iter().enumerate() {
        if tol > 0.0 {
            deviation.motors[k] = tol * (2.0 * uniform(&mut rng) - 1.0);
        }
    }
    if d.coulomb_max.is_some() {
        deviation.coulomb = uniform(&mut rng);
    }
    Sample {
        index,
        payload,
        energy,
        families,
        disturbance: DisturbanceSpec::PerJoint {
            until: Some(d.horizon),
            joints,
        },
        deviation,
    }
}

/// Piecewise-constant values (per joint, `segments` each over `[0, horizon)`) of the
/// segment means of `w`, by averaging 64 points per segment.
pub fn project(
    w: &DisturbanceSpec,
    channels: usize,
    horizon: f64,
    segments: usize,
) -> Vec<Vec<f64>> {
    let per = 64;
    let dt = horizon / (segments * per) as f64;
    let sig: Vec<Signal> = match w {
        DisturbanceSpec::PerJoint { joints, .. } => joints.clone(),
        DisturbanceSpec::Sinusoid {
            amplitude,
            frequency_hz,
            phase,
        } => (0..channels)
            .map(|i| Signal::Sines {
                amplitude: vec![amplitude[i]],
                frequency_hz: vec![frequency_hz[i]],
                phase: vec![phase.get(i).copied().unwrap_or(0.0)],
            })
            .collect(),
        DisturbanceSpec::Zero => vec![Signal::Zero; channels],
    };
    sig.iter()
        .map(|s| {
            (0..segments)
                .map(|k| {
                    (0..per)
                        .map(|j| s.value(((k * per + j) as f64 + 0.5) * dt))
                        .sum::<f64>()
                        / per as f64
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Same (seed, i), same sample; the energy target is met; payload within range.
    #[test]
    fn draws_are_reproducible_and_scaled() {
        let d = Distribution::default();
        for i in 0..60 {
            let a = draw(&d, 42, i, 2, 1e-3);
            assert_eq!(a, draw(&d, 42, i, 2, 1e-3));
            assert!((d.payload_min..=d.payload_max).contains(&a.payload));
            let DisturbanceSpec::PerJoint { joints, .. } = &a.disturbance else {
                panic!()
            };
            let e: f64 = joints.iter().map(|s| signal_energy(s, d.horizon)).sum();
            assert!((e / a.energy - 1.0).abs() < 1e-9, "{e} vs {}", a.energy);
            assert!(a.disturbance.build::<2>().is_ok());
        }
        assert_ne!(draw(&d, 42, 0, 2, 1e-3), draw(&d, 43, 0, 2, 1e-3));
    }

    /// The closed forms agree with the midpoint rule on a grid fine enough for the
    /// highest frequency (16 384 points per period), also for sines whose frequencies
    /// nearly coincide and near the band's top.
    #[test]
    fn energies_in_closed_form_match_a_fine_quadrature() {
        let h = 0.5;
        let cases = [
            Signal::Sines {
                amplitude: vec![0.7, -0.3, 1.1],
                frequency_hz: vec![1999.0, 1000.0 - 13.0, 1000.0 + 13.0],
                phase: vec![0.1, 2.0, -1.0],
            },
            Signal::Sines {
                amplitude: vec![1.0, 1.0],
                frequency_hz: vec![3.0, 3.0 + 1e-9],
                phase: vec![0.0, 0.5],
            },
            Signal::Steps {
                times: vec![0.1, 0.2, 0.45],
                levels: vec![1.0, -2.0, 0.5],
            },
            Signal::PiecewiseConstant {
                segment: 0.15,
                values: vec![0.3, -1.0, 2.0, 4.0],
            },
        ];
        for s in &cases {
            let exact = signal_energy(s, h);
            let fine = midpoint_energy(s, h, 1 << 24);
            assert!(
                (exact - fine).abs() <= 1e-6 * fine.max(1e-12),
                "{s:?}: {exact} vs {fine}"
            );
        }
    }

    /// With the band unset it reaches 2 / ts, and every drawn frequency stays in it; an
    /// aliased pair straddles 1 / ts symmetrically.
    #[test]
    fn the_default_band_reaches_twice_the_sampling_frequency() {
        let d = Distribution::default();
        let ts = 1e-3;
        assert_eq!(d.band(ts), (0.05, 2000.0));
        assert!(!d.narrowed(ts));
        let narrowed = Distribution {
            frequency_max_hz: Some(20.0),
            ..Distribution::default()
        };
        assert!(narrowed.narrowed(ts));
        assert!(narrowed.describe(ts).contains("this band only"));
        let mut pairs = 0;
        for i in 0..400 {
            let s = draw(&d, 7, i, 2, ts);
            let DisturbanceSpec::PerJoint { joints, .. } = &s.disturbance else {
                panic!()
            };
            for (fam, j) in s.families.iter().zip(joints) {
                if let Signal::Sines { frequency_hz, .. } = j {
                    for f in frequency_hz {
                        assert!((0.0..=2000.0 * (1.0 + 1e-12)).contains(f), "{fam:?} {f}");
                    }
                    if *fam == Family::Aliased {
                        pairs += 1;
                        let [a, b] = frequency_hz[..] else { panic!() };
                        assert!(((a + b) / 2.0 - 1000.0).abs() < 1e-9, "{a} {b}");
                    }
                }
            }
        }
        assert!(pairs > 0);
    }
}
