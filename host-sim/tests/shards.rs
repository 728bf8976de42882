//! A Monte Carlo flown in shards and merged gives the files of the same set flown on
//! one machine, byte for byte; a merge with a shard missing or given twice is refused.

use host_sim::campaigns::montecarlo::{
    Partial, Shard, merge, monte_carlo_on, run_shard, sample_every,
};
use host_sim::scenario::Scenario;

fn scenario() -> Scenario {
    Scenario::built_in("thesis-4")
        .expect("built-in")
        .with_duration(Some(400.0))
        .with_metrics_from(Some(100.0))
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    [
        "montecarlo.csv",
        "montecarlo.json",
        "mc_errors.png",
        "mc_nees.png",
    ]
    .iter()
    .map(|f| {
        let b = std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        ((*f).to_string(), b)
    })
    .collect()
}

#[test]
fn shards_merged_equal_the_unsharded_set() {
    let sc = scenario();
    let (runs, seed) = (7u64, 11u64);
    let tmp = std::env::temp_dir().join(format!("host-sim-shards-{}", std::process::id()));
    let (one, parts_dir, merged) = (tmp.join("one"), tmp.join("parts"), tmp.join("merged"));

    let mc = monte_carlo_on(&sc, runs as usize, seed, sample_every(&sc), Some(2), false)
        .expect("unsharded");
    assert_eq!(mc.aggregate.runs, 7);
    host_sim::campaigns::montecarlo::write(&one, &mc).expect("write");
    host_sim::files::plots::plot_mc(&one, &mc).expect("plots");

    // Three shards of 7 runs: 2 + 2 + 3, on one thread each, written and read back.
    let mut parts = Vec::new();
    for i in [2, 0, 1] {
        let shard: Shard = format!("{i}/3").parse().expect("shard");
        let p = run_shard(&sc, runs, seed, shard, Some(1), false).expect("shard");
        let path = p.write(&parts_dir).expect("write shard");
        parts.push(Partial::read(&path).expect("read shard"));
    }
    let lens: Vec<usize> = parts.iter().map(|p| p.outcomes.len()).collect();
    assert_eq!(lens, [3, 2, 2]);
    let m = merge(parts.clone()).expect("merge");
    host_sim::campaigns::montecarlo::write(&merged, &m).expect("write merged");
    host_sim::files::plots::plot_mc(&merged, &m).expect("plots");
    for ((name, a), (_, b)) in files(&one).iter().zip(files(&merged)) {
        assert!(
            *a == b,
            "{name} differs between the unsharded and the merged set"
        );
    }

    // A shard missing, or one given twice, is an error that says so.
    let e = merge(parts[..2].to_vec()).expect_err("missing");
    assert!(e.contains("2 of 7 runs missing"), "{e}");
    let mut twice = parts.clone();
    twice.push(parts[0].clone());
    let e = merge(twice).expect_err("twice");
    assert!(e.contains("more than one shard"), "{e}");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn shard_blocks_cover_every_run_once() {
    for runs in [0u64, 1, 7, 100, 10_000] {
        for count in [1u64, 3, 16, 1000] {
            let mut next = 0;
            for index in 0..count {
                let r = Shard { index, count }.indices(runs);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, runs);
        }
    }
    for bad in ["3/3", "1", "a/2", "0/0"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn a_failed_run_is_listed_with_its_seed_not_fatal() {
    let sc = scenario();
    let mut p = run_shard(&sc, 3, 5, Shard { index: 0, count: 1 }, Some(1), false).expect("set");
    let seed = p.outcomes[1].seed;
    p.outcomes[1].result = Err("driver: simulated failure".into());
    let m = merge(vec![p]).expect("merge");
    assert_eq!(m.aggregate.runs, 2);
    assert!(!m.aggregate.pass);
    let f = &m.aggregate.failures;
    assert_eq!(f.len(), 1);
    assert_eq!((f[0].index, f[0].seed), (1, seed));
    assert_eq!(f[0].error, "driver: simulated failure");
}
