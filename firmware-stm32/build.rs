//! Link arguments for the bare-metal build; nothing for the host build. The flight
//! binary puts its stack in CCM RAM and links defmt (the PIL binary links defmt, stack
//! in SRAM); the fixed-input example keeps the
//! default stack in SRAM (it runs under QEMU) and prints over semihosting.

use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=stack_ccm.x");
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    fs::copy("stack_ccm.x", out.join("stack_ccm.x")).expect("stack_ccm.x is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    // The flight binary only: QEMU's netduinoplus2 has no CCM RAM, so the
    // processor-in-the-loop build keeps its stack in SRAM.
    println!("cargo:rustc-link-arg-bin=firmware-stm32=-Tstack_ccm.x");
    println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    println!("cargo:rustc-link-arg-examples=-Tlink.x");
}
