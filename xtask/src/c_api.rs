//! `cargo xtask c-api`: the C API end to end. The header `bindings/c/include/ekf.h` is
//! generated from the crate by cbindgen and must match the committed one (`--write`
//! writes it); the host static library is linked into `bindings/c/tests/ekf_test.c`
//! with the host's `cc`, and the program run; the same library built for
//! thumbv7em-none-eabihf is linked with rust-lld, keeping only what the exported
//! functions reach, and its size reported.

use std::path::Path;
use std::process::Command;

/// The functions of the header, kept by the bare-metal link.
const EXPORTS: [&str; 8] = [
    "ekf_config_thesis",
    "ekf_create",
    "ekf_destroy",
    "ekf_init",
    "ekf_propagate",
    "ekf_update",
    "ekf_estimate",
    "ekf_health",
];

fn header(dir: &Path) -> Result<Vec<u8>, String> {
    let cfg = cbindgen::Config::from_file(dir.join("cbindgen.toml"))?;
    let bindings = cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(cfg)
        .generate()
        .map_err(|e| format!("cbindgen: {e}"))?;
    let mut out = Vec::new();
    bindings.write(&mut out);
    Ok(out)
}

fn check_header(dir: &Path, write: bool) -> Result<(), String> {
    let want = header(dir)?;
    let path = dir.join("include/ekf.h");
    if write {
        std::fs::create_dir_all(dir.join("include")).map_err(|e| e.to_string())?;
        std::fs::write(&path, &want).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
        return Ok(());
    }
    let have = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    if have != want {
        return Err(format!(
            "{} is not what cbindgen makes of bindings/c/src: run `cargo xtask c-api --write`",
            path.display()
        ));
    }
    println!("{}: matches the crate", path.display());
    Ok(())
}

fn build(target: Option<&str>) -> Result<(), String> {
    let mut cmd = Command::new("cargo");
    cmd.args(["build", "--quiet", "--release", "-p", "ekf-c"]);
    if let Some(t) = target {
        cmd.args(["--target", t]);
    }
    crate::run(&mut cmd).map(|_| ())
}

/// Compile and run the C test program on the host.
fn c_test(root: &Path, dir: &Path) -> Result<(), String> {
    build(None)?;
    let out_dir = root.join("target/c-api");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    let exe = out_dir.join("ekf_test");
    crate::run(
        Command::new("cc")
            .args([
                "-std=c11",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
            ])
            .arg("-I")
            .arg(dir.join("include"))
            .arg(dir.join("tests/ekf_test.c"))
            .arg(root.join("target/release/libekf_c.a"))
            .args(["-lpthread", "-ldl", "-lm", "-o"])
            .arg(&exe),
    )?;
    let out = Command::new(&exe)
        .output()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    print!("{}", String::from_utf8_lossy(&out.stdout));
    if !out.status.success() {
        return Err(format!("{} failed ({})", exe.display(), out.status));
    }
    Ok(())
}

/// Link the exported functions for Cortex-M4F and report the size.
fn thumb_size(root: &Path) -> Result<(), String> {
    let target = "thumbv7em-none-eabihf";
    build(Some(target))?;
    let lib = root.join(format!("target/{target}/release/libekf_c.a"));
    let elf = root.join("target/c-api/ekf_api_thumbv7em.elf");
    let mut cmd = Command::new(crate::llvm_tool("rust-lld")?);
    cmd.args(["-flavor", "gnu", "--gc-sections", "-e", "ekf_update"]);
    for f in EXPORTS {
        cmd.args(["-u", f]);
    }
    crate::run(cmd.arg(&lib).arg("-o").arg(&elf))?;
    let (text, data, bss) = crate::sizes(&crate::llvm_size()?, &elf)?;
    println!(
        "C API linked for {target}: text {text} B, data {data} B, bss {bss} B (bss: the \
         filter pool)"
    );
    Ok(())
}

/// The task.
pub fn c_api(write: bool) -> Result<(), String> {
    let root = crate::root();
    let dir = root.join("bindings/c");
    check_header(&dir, write)?;
    c_test(&root, &dir)?;
    thumb_size(&root)?;
    println!("c-api: passed");
    Ok(())
}
