//! Link arguments for the bare-metal build; nothing for the host build. Every image
//! keeps cortex-m-rt's stack at the top of SRAM (`_stack_start`) down to the end of
//! the statics (`_stack_end`): QEMU's STM32F405 has no core-coupled RAM, and the
//! flight image must boot there. The binaries link defmt; the fixed-input example
//! prints over semihosting.

use std::{env, fs, path::PathBuf};

#[path = "noise_fragment.rs"]
mod noise_fragment;

/// `noise.rs` in OUT_DIR: the gyro and magnetometer noise figures `config.rs` flies —
/// the datasheet/thesis ones, or those of the `host-sim characterize` fragment named by
/// `ADCS_NOISE_TOML` (a path).
fn noise_constants(out: &std::path::Path) {
    println!("cargo:rerun-if-env-changed=ADCS_NOISE_TOML");
    println!("cargo:rerun-if-changed=noise_fragment.rs");
    let (noise, source) = match env::var_os("ADCS_NOISE_TOML") {
        Some(path) => {
            let p = PathBuf::from(&path);
            println!("cargo:rerun-if-changed={}", p.display());
            let text = fs::read_to_string(&p)
                .unwrap_or_else(|e| panic!("ADCS_NOISE_TOML {}: {e}", p.display()));
            let n = noise_fragment::parse(&text)
                .unwrap_or_else(|e| panic!("ADCS_NOISE_TOML {}: {e}", p.display()));
            (n, format!("from {}", p.display()))
        }
        None => (
            noise_fragment::Noise::default(),
            "the datasheet's unless ADCS_NOISE_TOML names a fragment".to_string(),
        ),
    };
    let text = format!(
        "/// Gyro angle random walk N, °/√s.\npub const GYRO_ARW_DEG_SQRT_S: f32 = {:e};\n\
         /// Gyro rate random walk K, °/s/√s.\npub const GYRO_RRW_DEG_S_SQRT_S: f32 = {:e};\n\
         /// Magnetometer noise per axis, T ({}).\npub const MAG_NOISE_T: f32 = {:e};\n",
        // The thesis's Allan-variance figures and the ADIS16405 datasheet's
        // magnetometer noise (docs/simulator-defaults.md).
        noise.arw_deg_sqrt_s.unwrap_or(0.028),
        noise.rrw_deg_s_sqrt_s.unwrap_or(0.000_18),
        source,
        noise.mag_noise_t.unwrap_or(1.25e-7),
    );
    fs::write(out.join("noise.rs"), text).expect("OUT_DIR is writable");
}

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    noise_constants(&out);
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    println!("cargo:rustc-link-arg-examples=-Tlink.x");
}
