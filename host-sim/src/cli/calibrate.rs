//! `host-sim calibrate`: from a run folder's measurements, the attitude-independent
//! magnetometer calibration (TWOSTEP) against the reference field's magnitude, and the
//! gyro's scale factors and misalignments against the star fixes
//! ([`host_sim::analysis::gyro_batch`]); prints each parameter with its 1σ and writes
//! calibration.toml and the telecommands that apply them (0x185, 0x187).

use super::*;
use host_sim::analysis::gyro_batch::{
    self, GyroBatch, GyroNoise, GyroSample, NoiseFigures, StarFix,
};
use host_sim::analysis::twostep::{self, MagCalibration};
use host_sim::truth::math::{M3, Q, V3};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A run folder (its measurements.csv: the `mag` rows, readings in body axes and
    /// the on-board reference field, T).
    pub run_dir: PathBuf,
    /// The readings' white noise per axis, T (ADIS16405: 1.25e-7).
    #[arg(long, default_value_t = 1.25e-7)]
    pub noise_t: f64,
    /// The on-board reference field's error per inertial axis, 1σ, T: what its model
    /// leaves out (the external field: 6e-8 in `realistic`), correlated over
    /// `--field-error-tau-s`. It is in the 1σ, not the weights (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub field_error_t: f64,
    /// That error's correlation time, s.
    #[arg(long, default_value_t = 1800.0)]
    pub field_error_tau_s: f64,
    /// The calibration the readings already went through, `corrected = M (raw − b)`:
    /// M row-major, nine numbers [default: the identity].
    #[arg(long, value_delimiter = ',', num_args = 9)]
    pub current_matrix: Option<Vec<f64>>,
    /// Its bias b, three numbers, T [default: zero].
    #[arg(long, value_delimiter = ',', num_args = 3)]
    pub current_bias_t: Option<Vec<f64>>,
    /// The gyro's angle random walk N, °/√s (the simulator's ADIS16405 default).
    #[arg(long, default_value_t = 0.028)]
    pub gyro_arw_deg_sqrt_s: f64,
    /// Its rate random walk K, °/s/√s.
    #[arg(long, default_value_t = 0.00018)]
    pub gyro_rrw_deg_s_sqrt_s: f64,
    /// Its bias instability as a Gauss–Markov 1σ, °/s (0: none), taken in the
    /// weights as a further walk of density 2σ²/τ.
    #[arg(long, default_value_t = 0.0)]
    pub gyro_bias_instability_deg_s: f64,
    /// That bias instability's correlation time τ, s.
    #[arg(long, default_value_t = 300.0)]
    pub gyro_bias_tau_s: f64,
    /// The tracker's cross-boresight error, 3σ, arcsec (the thesis's 70″).
    #[arg(long, default_value_t = 70.0)]
    pub star_cross_arcsec_3sigma: f64,
    /// Its roll error about the boresight, 3σ, arcsec.
    #[arg(long, default_value_t = 70.0)]
    pub star_roll_arcsec_3sigma: f64,
    /// The boresight in body axes, three numbers.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [0.0, 0.0, 1.0])]
    pub star_boresight: Vec<f64>,
    /// 1σ of a fix's time tag against the gyro's clock, s (a fix taken while the
    /// body turns is weighted down by it).
    #[arg(long, default_value_t = 0.0)]
    pub star_time_sigma_s: f64,
    /// Output folder.
    #[arg(long, default_value = "out-calibrate")]
    pub out: PathBuf,
    /// Write into a non-empty output folder.
    #[arg(long)]
    pub force: bool,
}

pub fn exec(args: Args) -> Result<(), CliError> {
    if !(args.noise_t > 0.0 && args.noise_t.is_finite()) {
        return usage_error(format!(
            "--noise-t must be a positive figure in T, got {}",
            args.noise_t
        ));
    }
    if !(args.field_error_t >= 0.0
        && args.field_error_t.is_finite()
        && args.field_error_tau_s > 0.0
        && args.field_error_tau_s.is_finite())
    {
        return usage_error(format!(
            "--field-error-t must be ≥ 0 T and --field-error-tau-s > 0 s, got {} and {}",
            args.field_error_t, args.field_error_tau_s
        ));
    }
    let gyro_noise = match gyro_noise(&args) {
        Ok(n) => n,
        Err(e) => return usage_error(e),
    };
    if let Err(e) = check_out(&args.out, args.force) {
        return usage_error(&e);
    }
    let rows = match read_rows(&args.run_dir.join("measurements.csv")) {
        Ok(x) => x,
        Err(e) => return failed(format!("calibrate: {e}")),
    };
    let mut toml = String::new();
    let mut tc = String::new();
    let mut done = Vec::new();
    match mag_part(&args, &rows) {
        Ok(Some((t, c))) => {
            toml += &t;
            tc += &c;
            done.push("0x185 magnetometer");
        }
        Ok(None) => println!("magnetometer: no readings, not calibrated"),
        Err(e) => return failed(e),
    }
    match gyro_part(&rows, &gyro_noise) {
        Ok(Some((t, c))) => {
            toml += &t;
            tc += &c;
            done.push("0x187 gyro");
        }
        Ok(None) => println!("gyro: no star fixes to calibrate against"),
        Err(e) => return failed(e),
    }
    if done.is_empty() {
        return failed("calibrate: nothing to calibrate in this run folder");
    }
    let write = |name: &str, text: &str| -> Result<(), String> {
        std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
        let p = args.out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
    };
    if let Err(e) = write("calibration.toml", &toml).and_then(|_| write("telecommands.txt", &tc)) {
        return failed(e);
    }
    println!(
        "wrote {}/calibration.toml and telecommands.txt ({})",
        args.out.display(),
        done.join(", ")
    );
    Ok(())
}

/// The weights of the gyro calibration from the options, each checked.
fn gyro_noise(args: &Args) -> Result<GyroNoise, String> {
    let pos = |x: f64, k: &str| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(format!("{k} must be a positive figure, got {x}"))
        }
    };
    let non_negative = |x: f64, k: &str| {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(format!("{k} must be ≥ 0, got {x}"))
        }
    };
    if args.star_boresight.len() != 3 {
        return Err(format!(
            "--star-boresight takes three numbers x,y,z, got {}",
            args.star_boresight.len()
        ));
    }
    let b = V3::from_row_slice(&args.star_boresight);
    if !(b.norm().is_finite() && b.norm() > 0.0) {
        return Err("--star-boresight must be a non-zero vector".into());
    }
    Ok(GyroNoise::from_figures(&NoiseFigures {
        arw_deg_sqrt_s: pos(args.gyro_arw_deg_sqrt_s, "--gyro-arw-deg-sqrt-s")?,
        rrw_deg_s_sqrt_s: pos(args.gyro_rrw_deg_s_sqrt_s, "--gyro-rrw-deg-s-sqrt-s")?,
        bias_instability_deg_s: non_negative(
            args.gyro_bias_instability_deg_s,
            "--gyro-bias-instability-deg-s",
        )?,
        bias_tau_s: pos(args.gyro_bias_tau_s, "--gyro-bias-tau-s")?,
        star_cross_arcsec_3sigma: pos(args.star_cross_arcsec_3sigma, "--star-cross-arcsec-3sigma")?,
        star_roll_arcsec_3sigma: pos(args.star_roll_arcsec_3sigma, "--star-roll-arcsec-3sigma")?,
        star_boresight: b,
        star_time_sigma_s: non_negative(args.star_time_sigma_s, "--star-time-sigma-s")?,
    }))
}

/// The magnetometer's calibration.toml section and telecommand, if it has readings.
fn mag_part(args: &Args, rows: &Rows) -> Result<Option<(String, String)>, String> {
    if rows.mag.is_empty() {
        return Ok(None);
    }
    let m0 = args
        .current_matrix
        .as_ref()
        .map_or(M3::identity(), |v| M3::from_row_slice(v));
    let b0 = args
        .current_bias_t
        .as_ref()
        .map_or(V3::zeros(), |v| V3::from_row_slice(v));
    let field = twostep::FieldError {
        sigma_t: args.field_error_t,
        tau_s: args.field_error_tau_s,
    };
    let cal = twostep::calibrate_with_field_error(&rows.mag, args.noise_t, field)
        .map_err(|e| format!("calibrate: {} magnetometer readings: {e}", rows.mag.len()))?;
    print!("{}", table(&cal));
    let (m, bp) = cal
        .correction()
        .ok_or("calibrate: the estimated I + D is singular")?;
    // Composed with what the readings went through: H = M M₀ (raw − b₀ − M₀⁻¹ b′).
    let m0_inv = m0.try_inverse().ok_or("--current-matrix is singular")?;
    let (m1, b1) = (m * m0, b0 + m0_inv * bp);
    let cmd = flight::link::Command::MagCalibration {
        matrix: std::array::from_fn(|i| std::array::from_fn(|j| m1[(i, j)] as f32)),
        bias_t: std::array::from_fn(|i| b1[i] as f32),
    };
    let hex = checked_frame(&cmd, 1, "magnetometer calibration")?;
    Ok(Some((
        fragment(&cal, &m1, &b1),
        format!(
            "# magnetometer calibration, APID 0x185, sequence 1: the SLIP frame in hex\n{hex}\n"
        ),
    )))
}

/// The gyro's calibration.toml section and telecommand, if there are star fixes.
fn gyro_part(rows: &Rows, noise: &GyroNoise) -> Result<Option<(String, String)>, String> {
    if rows.stars.len() < 2 || rows.gyro.len() < 2 {
        return Ok(None);
    }
    let cal = gyro_batch::calibrate(&rows.gyro, &rows.stars, noise).map_err(|e| {
        format!(
            "calibrate: {} gyro samples, {} star fixes: {e}",
            rows.gyro.len(),
            rows.stars.len()
        )
    })?;
    print!("{}", gyro_table(&cal));
    let terms = cal.correction.map(|x| x as f32);
    let cmd = flight::link::Command::GyroCalibration { terms };
    let hex = checked_frame(&cmd, 2, "gyro calibration")?;
    Ok(Some((
        gyro_fragment(&cal),
        format!("# gyro calibration, APID 0x187, sequence 2: the SLIP frame in hex\n{hex}\n"),
    )))
}

/// `cmd` framed with `seq` and checked by the flight software's own parser, in hex.
fn checked_frame(cmd: &flight::link::Command, seq: u16, what: &str) -> Result<String, String> {
    use host_sim::ground::{FrameCheck, checked_frame};
    let frame = checked_frame(cmd, seq).map_err(|e| match e {
        FrameCheck::TooLong => format!("calibrate: the {what} does not fit a frame"),
        FrameCheck::Refused(e) => format!(
            "calibrate: the flight software would refuse this {what} ({e:?}); check the readings"
        ),
    })?;
    Ok(frame.iter().map(|b| format!("{b:02x}")).collect())
}

/// What calibrate reads from measurements.csv.
#[derive(Default)]
struct Rows {
    mag: Vec<twostep::Reading>,
    gyro: Vec<GyroSample>,
    stars: Vec<StarFix>,
}

/// The `mag` rows (readings m1..m3, the reference field r1..r3 in inertial axes), the
/// `gyro` rows (rates m1..m3) and the `star` rows (quaternion m1..m4, scalar last).
fn read_rows(path: &std::path::Path) -> Result<Rows, String> {
    let mut rd = host_sim::table::open(path)?;
    let mut rows = Rows::default();
    for (line, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let f = |i: usize| -> Result<f64, String> {
            rec.get(i)
                .and_then(|s| s.trim().parse::<f64>().ok())
                .ok_or_else(|| {
                    format!(
                        "{}: row {}: field {i} is not a number",
                        path.display(),
                        line + 2
                    )
                })
        };
        match rec.get(1) {
            Some("mag") => {
                rows.mag.push(twostep::Reading {
                    t: f(0)?,
                    b: V3::new(f(2)?, f(3)?, f(4)?),
                    h: V3::new(f(6)?, f(7)?, f(8)?),
                });
            }
            Some("gyro") => rows.gyro.push(GyroSample {
                t: f(0)?,
                rate: V3::new(f(2)?, f(3)?, f(4)?),
            }),
            Some("star") => rows.stars.push(StarFix {
                t: f(0)?,
                q: Q::new(f(2)?, f(3)?, f(4)?, f(5)?),
            }),
            _ => {}
        }
    }
    // Fixes arrive late and in tag order; the estimator wants both in time order.
    rows.stars.sort_by(|a, b| a.t.total_cmp(&b.t));
    rows.gyro.sort_by(|a, b| a.t.total_cmp(&b.t));
    rows.mag.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(rows)
}

fn gyro_table(c: &GyroBatch) -> String {
    let mut s = format!(
        "{} star fixes ({} left out by the gate), fix NIS mean {:.2} (3 expected); turned {:.0}/{:.0}/{:.0} rad about x/y/z\n",
        c.fixes, c.refused, c.nis_mean, c.turned_rad.x, c.turned_rad.y, c.turned_rad.z
    );
    s += "gyro term        G − I estimate    1σ     correction N     1σ\n";
    for (j, &(r, k)) in ekf_core::GYRO_CAL_TERMS.iter().enumerate() {
        let (unit, scale) = if j < 3 { ("ppm", 1e6) } else { ("µrad", 1e6) };
        let d = c.g[(r, k)] - if r == k { 1.0 } else { 0.0 };
        s += &format!(
            "G{}{}        {:>10.1} {unit:<4} {:>7.1}  {:>10.1} {unit:<4} {:>7.1}\n",
            r + 1,
            k + 1,
            d * scale,
            c.g_sigma[j] * scale,
            c.correction[j] * scale,
            c.correction_sigma[j] * scale
        );
    }
    s
}

fn gyro_fragment(c: &GyroBatch) -> String {
    let list = |v: &[f64; 9], fmt: fn(f64) -> String| {
        v.iter().map(|&x| fmt(x)).collect::<Vec<_>>().join(", ")
    };
    let row = |i: usize| {
        format!(
            "[{:.9}, {:.9}, {:.9}]",
            c.g[(i, 0)],
            c.g[(i, 1)],
            c.g[(i, 2)]
        )
    };
    format!(
        "# host-sim calibrate: the gyro against {} star fixes (fix NIS mean {:.2}).\n\
         # g: G of ω̃ = G ω + b (body axes of the fixes); the terms of G − I and of the\n\
         # correction N = I − G⁻¹ in ekf_core::GYRO_CAL_TERMS order (scale factors, then\n\
         # misalignments, rad), each with its 1σ; N is what the 0x187 telecommand sets.\n\
         [gyro_calibration]\n\
         g = [{}, {}, {}]\n\
         g_sigma = [{}]\n\
         correction = [{}]\n\
         correction_sigma = [{}]\n\
         bias_rad_s = [{:.4e}, {:.4e}, {:.4e}]\n",
        c.fixes,
        c.nis_mean,
        row(0),
        row(1),
        row(2),
        list(&c.g_sigma, |x| format!("{x:.2e}")),
        list(&c.correction, |x| format!("{x:.4e}")),
        list(&c.correction_sigma, |x| format!("{x:.2e}")),
        c.bias_rad_s.x,
        c.bias_rad_s.y,
        c.bias_rad_s.z
    )
}

fn table(c: &MagCalibration) -> String {
    let mut s = format!(
        "{} magnetometer readings; magnitude residual RMS {:.1} nT\n",
        c.n,
        c.residual_rms_t * 1e9
    );
    s += "parameter        estimate          1σ\n";
    for (i, a) in ["x", "y", "z"].iter().enumerate() {
        s += &format!(
            "bias {a}     {:>10.2} nT {:>8.2} nT\n",
            c.bias_t[i] * 1e9,
            c.bias_sigma_t[i] * 1e9
        );
    }
    for (k, &(i, j)) in twostep::SYM.iter().enumerate() {
        s += &format!(
            "D{}{}        {:>10.1} ppm {:>7.1} ppm\n",
            i + 1,
            j + 1,
            c.d[(i, j)] * 1e6,
            c.d_sigma[k] * 1e6
        );
    }
    s
}

fn fragment(c: &MagCalibration, m1: &M3, b1: &V3) -> String {
    let row = |i: usize| format!("[{:.9}, {:.9}, {:.9}]", m1[(i, 0)], m1[(i, 1)], m1[(i, 2)]);
    format!(
        "# host-sim calibrate: TWOSTEP over {} readings (residual RMS {:.1} nT).\n\
         # The estimate: bias b (T) and D (symmetric) of B = (I + D)⁻¹ (H + b + ε), each\n\
         # with its 1σ; then the calibration to uplink, corrected = matrix · (raw − bias_t).\n\
         [magnetometer_calibration]\n\
         bias_t = [{:.4e}, {:.4e}, {:.4e}]\n\
         bias_sigma_t = [{:.2e}, {:.2e}, {:.2e}]\n\
         d = [{:.3e}, {:.3e}, {:.3e}, {:.3e}, {:.3e}, {:.3e}]\n\
         d_sigma = [{:.2e}, {:.2e}, {:.2e}, {:.2e}, {:.2e}, {:.2e}]\n\
         matrix = [{}, {}, {}]\n\
         uplink_bias_t = [{:.4e}, {:.4e}, {:.4e}]\n",
        c.n,
        c.residual_rms_t * 1e9,
        c.bias_t.x,
        c.bias_t.y,
        c.bias_t.z,
        c.bias_sigma_t.x,
        c.bias_sigma_t.y,
        c.bias_sigma_t.z,
        c.d[(0, 0)],
        c.d[(1, 1)],
        c.d[(2, 2)],
        c.d[(0, 1)],
        c.d[(0, 2)],
        c.d[(1, 2)],
        c.d_sigma[0],
        c.d_sigma[1],
        c.d_sigma[2],
        c.d_sigma[3],
        c.d_sigma[4],
        c.d_sigma[5],
        row(0),
        row(1),
        row(2),
        b1.x,
        b1.y,
        b1.z
    )
}
