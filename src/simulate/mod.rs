//! Simulated measurements (paper section V): exact FE responses at a sensor set,
//! contaminated with seeded Gaussian noise whose standard deviation is a fraction of each
//! reading (section VI-A: "the standard deviations of the errors are 5% of the respective
//! translations or rotations"); optional systematic force bias (true loads = nominal ×
//! factor, Fig. 5), the reference-point scheme for rotations, averaged branch-end rotations
//! (section V's third error source, [`averaging`]) and the load layouts of section VI
//! ([`loads`]).
//!
//! Every translation and rotation of the cube under its 20 load cases, 5 % noise, each reading
//! measured absolutely: each σ is 5 % of the exact reading, and the normalized errors
//! (y − y_exact)/σ have mean square 1 (within 4 standard errors of it, √(2/n) each):
//!
//! ```
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let opts = SimulateOptions { reference: false, seed: 7, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("all")?, &opts)?;
//! let n = sim.readings.len() as f64;
//! let mut z2 = 0.0;
//! for (r, exact) in sim.readings.iter().zip(&sim.exact) {
//!     let sigma = r.sigma.expect("a simulated reading carries its sigma");
//!     assert!((sigma - 0.05 * exact.abs()).abs() <= 1e-12 * sigma);
//!     z2 += ((r.value - exact) / sigma).powi(2) / n;
//! }
//! assert!((z2 - 1.0).abs() < 4.0 * (2.0 / n).sqrt(), "mean square {z2} over {n} readings");
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

pub mod averaging;
pub mod loads;

pub use averaging::Averaging;
pub use loads::{joint_load_cases, with_load_layout, Layout, LoadLayout};

use crate::analysis::solve;
use crate::frame::{DofLabel, Structure};
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Why a simulation (or a load layout) cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulateError {
    /// A simulation option out of its range.
    #[error("{name} = {value}: {why}")]
    BadOption {
        /// The option's name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        why: &'static str,
    },
    /// More load cases asked for than the model has.
    #[error("asked for {asked} load cases, the model has {have}")]
    TooManyCases {
        /// The number asked for.
        asked: usize,
        /// The model's number of load cases.
        have: usize,
    },
    /// A reading whose σ would be 0 (relative noise on an exact value of 0, no floor).
    #[error(
        "{reading}: its sigma would be 0 (relative noise of an exact value of 0); give an absolute \
         floor (floor=(translation, rotation), --floor) or absolute noise, or drop the sensor"
    )]
    ZeroSigma {
        /// The reading's label.
        reading: String,
    },
    /// A load layout name other than `at_joint`, `away` or `both`.
    #[error("unknown load layout '{name}' (expected one of at_joint, away, both)")]
    UnknownLayout {
        /// The name given.
        name: String,
    },
    /// A joint id that the model does not have.
    #[error("no joint '{joint}' in the model")]
    UnknownJoint {
        /// The id given.
        joint: String,
    },
    /// A load layout that names no joint, on a model without exactly one.
    #[error("the model has {joints} joints: name the one the load layout is for")]
    JointRequired {
        /// The model's number of joints.
        joints: usize,
    },
    /// A branch element of a joint that the model does not have.
    #[error("joint '{joint}': branch element {element} is not in the model")]
    UnknownBranch {
        /// The joint's id.
        joint: String,
        /// The element id given.
        element: u64,
    },
    /// Averaged rotations that cannot be read along a branch element.
    #[error("averaged rotations along element {element}: {why}")]
    Averaging {
        /// The branch element's id.
        element: u64,
        /// Why not.
        why: String,
    },
}

/// How readings are simulated. σ of a reading y is `relative`·|y| (the paper's model), or
/// `absolute`, raised to `floor` when one is given; with `relative` = 0 the readings are
/// exact and carry σ = `weight_relative`·|y| (raised to `floor`) for the weighting.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Relative standard deviation of the noise (paper: 0.05); 0 = exact readings.
    pub relative: f64,
    /// Absolute standard deviation for every reading (overrides `relative`).
    pub absolute: Option<f64>,
    /// Optional absolute floor on σ: [translations (m), rotations (rad)]. None: the paper's
    /// purely relative σ, and a reading whose σ would be 0 is an error.
    pub floor: Option<[f64; 2]>,
    /// Relative σ written for the weighting when `relative` = 0 (exact readings).
    pub weight_relative: f64,
    /// Seed of the random number generator (StdRng) that draws the noise: the same seed gives the
    /// same readings.
    pub seed: u64,
    /// True loads = nominal × bias (1 = no bias; the paper uses 0.9).
    pub bias: f64,
    /// Reference-point scheme: per case and rotation component, the first rotation
    /// sensor is measured absolutely and the others relative to it (V_m non-diagonal).
    /// On by default, as in the paper: without it the rigid-body rotation of the joint
    /// swamps the relative rotations that carry the information.
    pub reference: bool,
    /// Use only the first `cases` load cases (all when None).
    pub cases: Option<usize>,
    /// Branch-end rotations read as the average of several stations (section V).
    pub averaging: Option<Averaging>,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            relative: 0.05,
            absolute: None,
            floor: None,
            weight_relative: 0.05,
            seed: 0,
            bias: 1.0,
            reference: true,
            cases: None,
            averaging: None,
        }
    }
}

impl SimulateOptions {
    /// Every option in range, else a [`SimulateError::BadOption`] naming it.
    ///
    /// # Errors
    ///
    /// [`SimulateError::BadOption`] naming the first noise option out of range, or the errors of
    /// [`Averaging::validate`] for the averaging.
    pub fn validate(&self) -> Result<(), SimulateError> {
        let bad = |name, value, why| Err(SimulateError::BadOption { name, value, why });
        if !(self.relative.is_finite() && self.relative >= 0.0) {
            return bad("relative noise", self.relative, "must be finite and >= 0");
        }
        if let Some(a) = self.absolute {
            if !(a.is_finite() && a > 0.0) {
                return bad("absolute noise", a, "must be finite and > 0");
            }
        }
        if let Some(f) = self.floor {
            for (name, v) in [("translation floor", f[0]), ("rotation floor", f[1])] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(name, v, "must be finite and >= 0");
                }
            }
        }
        if !(self.weight_relative.is_finite() && self.weight_relative > 0.0) {
            return bad("weight_relative", self.weight_relative, "must be finite and > 0");
        }
        if !(self.bias.is_finite() && self.bias > 0.0) {
            return bad("force bias", self.bias, "must be finite and > 0");
        }
        if let Some(a) = &self.averaging {
            a.validate()?;
        }
        Ok(())
    }

    /// σ of one reading of noise-free value `v`, averaged over `n` stations.
    pub(crate) fn sigma(&self, v: f64, rotation: bool, n: usize) -> f64 {
        let rel = if self.relative > 0.0 {
            self.relative
        } else {
            self.weight_relative
        };
        let base = self.absolute.unwrap_or(rel * v.abs());
        let base = self.floor.map_or(base, |f| base.max(f[rotation as usize]));
        base / (n as f64).sqrt()
    }

    /// Whether noise is drawn (false: exact readings).
    fn noisy(&self) -> bool {
        self.absolute.is_some() || self.relative > 0.0
    }
}

/// Simulated readings with their covariance V_m and the exact (noise-free) values.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// The readings with their σ: load case by load case, the sensors in their order within each.
    pub readings: Vec<Reading>,
    /// Their covariance V_m (non-diagonal with the reference-point scheme).
    pub V_m: Mat<f64>,
    /// The noise-free readings (with averaging: the noise-free average of the stations).
    pub exact: Vec<f64>,
}

/// Simulated readings of `sensors` under the model's load cases (section V).
///
/// # Errors
///
/// - The errors of [`SimulateOptions::validate`].
/// - [`SimulateError::TooManyCases`] when the number of cases asked is 0 or more than the
///   model has.
/// - The [`FrameError`](crate::frame::FrameError) of [`Structure::readout`] for a sensor that
///   is not a DOF of the structure.
/// - The errors of [`solve`] at `params`.
/// - [`SimulateError::Averaging`] for an averaged branch-end rotation on a branch with a
///   rigid offset or shear areas, or whose stations do not fit inside the member.
/// - [`SimulateError::ZeroSigma`] for a reading whose σ is zero, and
///   [`NumericalError::Overflow`](crate::NumericalError::Overflow) for a σ, value or
///   covariance entry that is not finite.
pub fn simulate(
    s: &Structure,
    params: &[Vec<f64>],
    sensors: &[DofLabel],
    opts: &SimulateOptions,
) -> Result<Simulated, Error> {
    opts.validate()?;
    let ncase = opts.cases.unwrap_or(s.n_cases());
    if ncase == 0 || ncase > s.n_cases() {
        return Err(SimulateError::TooManyCases {
            asked: ncase,
            have: s.n_cases(),
        }
        .into());
    }
    let (sensors, dofs) = distinct_sensors(s, sensors)?;
    let U = solve(s, params)?.U;
    let exact = Exact::read(s, &U, &sensors, &dofs, ncase, opts)?;
    let (value, V) = exact.draw(ncase, opts)?;
    exact.check_finite(&value, &V)?;
    let n = value.len();
    let readings = (0..n)
        .map(|i| Reading {
            case: s.case_names[exact.meta[i].0].clone(),
            label: exact.meta[i].1,
            value: value[i],
            sigma: Some(V[(i, i)].sqrt()),
        })
        .collect();
    Ok(Simulated {
        readings,
        V_m: V,
        exact: exact.values,
    })
}

/// The sensors with their readouts, where labels that are one reading
/// ([`Structure::reading_key`]: tied into one DOF by rigid joint springs, a joint's translation
/// with and without a branch) measure the same thing: the first of them is kept.
fn distinct_sensors(s: &Structure, sensors: &[DofLabel]) -> Result<(Vec<DofLabel>, Vec<crate::frame::Readout>), Error> {
    let all: Vec<crate::frame::Readout> = sensors
        .iter()
        .map(|l| s.readout("sensor", l))
        .collect::<Result<_, _>>()?;
    let mut seen = std::collections::HashSet::new();
    Ok(sensors
        .iter()
        .zip(all)
        .filter(|(l, g)| seen.insert(s.reading_key(l, g)))
        .map(|(l, g)| (*l, g))
        .unzip())
}

/// The noise-free readings, case by case and sensor by sensor, with each one's (case, label)
/// and its number of averaged stations.
struct Exact<'s> {
    s: &'s Structure,
    opts: &'s SimulateOptions,
    values: Vec<f64>,
    meta: Vec<(usize, DofLabel)>,
    stations: Vec<usize>,
}

impl<'s> Exact<'s> {
    /// Read every sensor in each of the first `ncase` cases of the solution U (force bias and
    /// branch-end averaging applied).
    fn read(
        s: &'s Structure,
        U: &Mat<f64>,
        sensors: &[DofLabel],
        dofs: &[crate::frame::Readout],
        ncase: usize,
        opts: &'s SimulateOptions,
    ) -> Result<Exact<'s>, Error> {
        let is_branch_end = |l: &DofLabel| l.branch.is_some() && l.dof.is_rotation();
        let (mut values, mut meta, mut stations) = (vec![], vec![], vec![]);
        for c in 0..ncase {
            for (l, g) in sensors.iter().zip(dofs) {
                let (v, n) = match &opts.averaging {
                    Some(a) if is_branch_end(l) => (averaging::averaged_rotation(s, U, c, l, a)?, a.points),
                    _ => (g.eval(|d| U[(d, c)]), 1),
                };
                values.push(opts.bias * v);
                meta.push((c, *l));
                stations.push(n);
            }
        }
        Ok(Exact {
            s,
            opts,
            values,
            meta,
            stations,
        })
    }

    /// What reading `i` is, for errors.
    fn what(&self, i: usize) -> String {
        format!(
            "simulated reading {i} ({}, case '{}')",
            self.meta[i].1, self.s.case_names[self.meta[i].0]
        )
    }

    /// The σ of reading `i` at value `v` (positive and finite, else a named error).
    fn sigma(&self, i: usize, v: f64) -> Result<f64, Error> {
        let sd = self.opts.sigma(v, self.meta[i].1.dof.is_rotation(), self.stations[i]);
        crate::error::finite_or_overflow(|| format!("{}: sigma", self.what(i)), sd)?;
        if sd > 0.0 {
            Ok(sd)
        } else {
            Err(SimulateError::ZeroSigma { reading: self.what(i) }.into())
        }
    }

    /// The noisy readings and their covariance V_m: with the reference-point scheme, each
    /// case's rotations about one axis share the first one's error (and its variance); every
    /// other reading has an independent error. One seeded stream, drawn in reading order.
    fn draw(&self, ncase: usize, opts: &SimulateOptions) -> Result<(Vec<f64>, Mat<f64>), Error> {
        let exact = &self.values;
        let draw = if opts.noisy() { 1.0 } else { 0.0 };
        let mut rng = rand::rngs::StdRng::seed_from_u64(opts.seed);
        let mut z = || -> f64 { draw * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng) };
        let n = exact.len();
        let mut value = vec![0.0; n];
        let mut V = Mat::<f64>::zeros(n, n);
        let mut done = vec![false; n];
        if opts.reference {
            for c in 0..ncase {
                for comp in [3usize, 4, 5] {
                    let group: Vec<usize> = (0..n)
                        .filter(|&i| self.meta[i].0 == c && self.meta[i].1.dof.index() == comp)
                        .collect();
                    let Some(&r) = group.first() else { continue };
                    let sr = self.sigma(r, exact[r])?;
                    let ref_meas = exact[r] + sr * z();
                    for &i in &group {
                        done[i] = true;
                        for &j in &group {
                            V[(i, j)] = sr * sr;
                        }
                        if i == r {
                            value[i] = ref_meas;
                        } else {
                            let rel = exact[i] - exact[r];
                            let si = self.sigma(i, rel)?;
                            value[i] = ref_meas + rel + si * z();
                            V[(i, i)] += si * si;
                        }
                    }
                }
            }
        }
        for i in 0..n {
            if !done[i] {
                let si = self.sigma(i, exact[i])?;
                value[i] = exact[i] + si * z();
                V[(i, i)] = si * si;
            }
        }
        Ok((value, V))
    }

    /// Every exact value, noisy value and covariance entry finite (an overflow is named).
    fn check_finite(&self, value: &[f64], V: &Mat<f64>) -> Result<(), Error> {
        let n = value.len();
        for i in 0..n {
            crate::error::finite_or_overflow(|| format!("{}: exact value", self.what(i)), self.values[i])?;
            crate::error::finite_or_overflow(|| format!("{}: noisy value", self.what(i)), value[i])?;
            for j in 0..n {
                crate::error::finite_or_overflow(|| format!("{}: covariance V_m[{i}][{j}]", self.what(i)), V[(i, j)])?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(zero_case: bool) -> Structure {
        let mut m = crate::examples::cube::cube();
        m.load_cases.truncate(3);
        if zero_case {
            for l in &mut m.load_cases[1].loads {
                l.value = 0.0;
            }
        }
        Structure::build(&m).unwrap()
    }

    fn joint_sensors(s: &Structure) -> Vec<DofLabel> {
        s.sensor_set("joint").unwrap()
    }

    #[test]
    fn relative_noise_has_the_papers_sigma_and_exact_readings_weight_at_five_percent() {
        let s = cube(false);
        let sens = joint_sensors(&s);
        let p = s.nominal_parameters();
        let opts = SimulateOptions {
            reference: false,
            ..Default::default()
        };
        let sim = simulate(&s, &p, &sens, &opts).unwrap();
        for (r, e) in sim.readings.iter().zip(&sim.exact) {
            let sd = r.sigma.unwrap();
            assert!((sd - 0.05 * e.abs()).abs() <= 1e-15 * e.abs(), "{sd} vs {e}");
        }
        let exact = SimulateOptions {
            relative: 0.0,
            ..opts.clone()
        };
        let sim0 = simulate(&s, &p, &sens, &exact).unwrap();
        for ((r, e), r5) in sim0.readings.iter().zip(&sim0.exact).zip(&sim.readings) {
            assert_eq!(r.value, *e);
            assert_eq!(r.sigma, r5.sigma);
        }
    }

    #[test]
    fn a_zero_reading_without_a_floor_is_named_and_a_floor_rescues_it() {
        let s = cube(true);
        let sens = joint_sensors(&s);
        let p = s.nominal_parameters();
        let e = simulate(&s, &p, &sens, &SimulateOptions::default()).unwrap_err();
        match e {
            Error::Simulate(SimulateError::ZeroSigma { reading }) => assert!(reading.contains("case02"), "{reading}"),
            other => panic!("expected ZeroSigma, got {other:?}"),
        }
        let floored = SimulateOptions {
            floor: Some([1e-9, 1e-9]),
            ..Default::default()
        };
        let sim = simulate(&s, &p, &sens, &floored).unwrap();
        let zero: Vec<_> = sim.readings.iter().filter(|r| r.case == "case02").collect();
        assert!(zero.iter().all(|r| r.sigma.unwrap() >= 1e-9));
        let bad = SimulateOptions {
            floor: Some([-1.0, 0.0]),
            ..Default::default()
        };
        assert!(matches!(
            simulate(&s, &p, &sens, &bad),
            Err(Error::Simulate(SimulateError::BadOption {
                name: "translation floor",
                ..
            }))
        ));
    }

    #[test]
    fn averaging_divides_the_noise_by_the_root_of_the_stations_and_moves_the_mean() {
        let s = cube(false);
        let sens: Vec<DofLabel> = joint_sensors(&s).into_iter().filter(|l| l.branch.is_some()).collect();
        let p = s.nominal_parameters();
        let base = SimulateOptions {
            reference: false,
            ..Default::default()
        };
        let one = simulate(&s, &p, &sens, &base).unwrap();
        let avg = Averaging {
            points: 4,
            spacing: 0.01,
        };
        let four = simulate(
            &s,
            &p,
            &sens,
            &SimulateOptions {
                averaging: Some(avg),
                ..base.clone()
            },
        )
        .unwrap();
        // One station is the branch end itself.
        let same = simulate(
            &s,
            &p,
            &sens,
            &SimulateOptions {
                averaging: Some(Averaging {
                    points: 1,
                    spacing: 0.01,
                }),
                ..base
            },
        )
        .unwrap();
        assert_eq!(same.exact, one.exact);
        let mut moved = 0;
        for ((a, b), r) in one.exact.iter().zip(&four.exact).zip(&four.readings) {
            assert!((r.sigma.unwrap() - 0.05 * b.abs() / 2.0).abs() <= 1e-15 * b.abs());
            moved += ((a - b).abs() > 1e-6 * a.abs()) as usize;
        }
        assert!(
            moved > sens.len(),
            "the stations' mean differs from the branch-end rotation"
        );
        let far = Averaging {
            points: 30,
            spacing: 0.01,
        };
        let e = simulate(
            &s,
            &p,
            &sens,
            &SimulateOptions {
                averaging: Some(far),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, Error::Simulate(SimulateError::Averaging { .. })), "{e:?}");
    }
}
