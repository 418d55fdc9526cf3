//! The memory estimate (README "Memory") against hand-computed numbers, the paper's
//! configuration, saturation on absurd sizes and the reading of /proc/meminfo.

use mahdrl::config::Config;
use mahdrl::memory::{self, Estimate, Workload};
use mahdrl::schemes::kind::Scheme;
use mahdrl::schemes::PlayedEpisode;
use std::path::Path;

/// configs/example.toml (U = 2, W = 4, K = 4) with 10 slots, 16-unit networks, batches of 8
/// and replays of 1000.
fn tiny(extra: &[&str]) -> Config {
    let mut set: Vec<String> = [
        "scenario.slots=10",
        "sac.hidden=[16,16]",
        "dqn.hidden=[16,16]",
        "sac.batch=8",
        "dqn.batch=8",
        "sac.buffer=1000",
        "dqn.buffer=1000",
        // the paper's DQN target, whose replay stores no next-valid mask
        "dqn.target_actions=\"all\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    set.extend(extra.iter().map(|s| s.to_string()));
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/example.toml");
    Config::load(Some(&example), &set).unwrap()
}

fn parts(e: &Estimate) -> Vec<(&'static str, u128)> {
    e.parts.iter().map(|p| (p.what, p.bytes)).collect()
}

// Dimensions of the tiny config: U = 2, W = 4, K = 4, T = 10; tier-1 observation
// O = 3·4 + 3 = 15 plus the default extras t/T and 2·4 offsets = 24, state S = 2·24 = 48,
// action A = 3, S + A = 51; tier-2 observation 4 + 3 = 7.
//
// SAC (hidden [16, 16]); an MLP's parameters are Σ (fan_in + 1)·fan_out:
//   actor 24→16→16→6: 25·16 + 17·16 + 17·6 = 400 + 272 + 102 = 774
//   V     48→16→16→1: 49·16 + 17·16 + 17   = 784 + 272 + 17  = 1073 (V̄ the same, target)
//   Q     51→16→16→1: 52·16 + 17·16 + 17   = 832 + 272 + 17  = 1121 (Q1 and Q2)
//   trained 774 + 1073 + 2·1121 = 4089, target 1073
//   activations 8 copies · 4 bytes · batch 8 · (16 + 16 + 51) = 256·83 = 21248
//   bytes 20·4089 + 4·1073 + 21248 = 81780 + 4292 + 21248 = 107320 per UAV
//   file 4·(3·4089 + 1073) = 4·13340 = 53360
// DQN 7→16→16→4: 8·16 + 17·16 + 17·4 = 128 + 272 + 68 = 468, trained and target
//   activations 256·(16 + 16 + 7) = 9984
//   bytes 20·468 + 4·468 + 9984 = 9360 + 1872 + 9984 = 21216 per UAV
//   file 4·(3·468 + 468) = 7488
// Replays: 1000 rows grow to 1024
//   SAC row 2·48 + 2·24 + 3 + 1 + 1 = 149 floats: 1024·149·4 = 610304 per UAV
//   DQN row 2·7 + 3 = 17 values: 1024·17·4 = 69632 per UAV
// Environment 64·U·W + 128·W + 256·U + 32·U·K = 512 + 512 + 512 + 256 = 1792;
//   trainer scratch 4·(2·S + K·U·7) = 4·(96 + 56) = 608
// One recorded episode: per slot 48 + 96·4 + 256·2 + 96·4·2 = 48 + 384 + 512 + 768 = 1712,
//   10 slots and the episodes.csv row: 17120 + 160 = 17280
const PROGRAM: u128 = 16 << 20; // 16777216

#[test]
fn train_estimate_of_the_tiny_config_is_the_hand_computed_one() {
    let e = Estimate::of(
        &tiny(&[]),
        &Workload::Train {
            schemes: vec![Scheme::Mahdrl],
        },
    );
    assert_eq!(
        parts(&e),
        vec![
            ("the program", PROGRAM),
            ("SAC/DDPG networks", 2 * 107320),
            ("DQN networks", 2 * 21216),
            ("SAC/DDPG replays at capacity", 2 * 610304),
            ("DQN replays at capacity", 2 * 69632),
            // the largest file is a SAC replay: 3·610304
            ("checkpoint copies of the largest file", 1830912),
            ("environment", 1792 + 608),
        ]
    );
    // 16777216 + 214640 + 42432 + 1220608 + 139264 + 1830912 + 2400
    assert_eq!(e.total(), 20227472);

    // random-wdc has no DQN: no DQN networks or replays.
    let e = Estimate::of(
        &tiny(&[]),
        &Workload::Train {
            schemes: vec![Scheme::RandomWdc],
        },
    );
    assert_eq!(e.total(), PROGRAM + 214640 + 1220608 + 1830912 + 2400);
}

#[test]
fn simulate_estimate_counts_no_networks_and_a_window_of_records() {
    // A huge network does not matter to simulate.
    let cfg = tiny(&["sac.hidden=[100000,100000]"]);
    let e = Estimate::of(
        &cfg,
        &Workload::Simulate {
            episodes: 3,
            threads: 2,
        },
    );
    assert_eq!(
        parts(&e),
        vec![
            ("the program", PROGRAM),
            ("environments (one per worker thread)", 2 * 1792),
            // min(3 episodes, 4·2) = 3 recorded episodes
            ("per-episode records", 3 * 17280),
            ("episode summaries", 3 * 4096),
        ]
    );
    // 100 episodes on 2 threads: records of 4·2 = 8 episodes, summaries of all 100.
    let e = Estimate::of(
        &cfg,
        &Workload::Simulate {
            episodes: 100,
            threads: 2,
        },
    );
    assert_eq!(e.total(), PROGRAM + 2 * 1792 + 8 * 17280 + 100 * 4096);
}

#[test]
fn eval_estimate_counts_networks_per_worker_and_no_replay() {
    let e = Estimate::of(
        &tiny(&[]),
        &Workload::Eval {
            episodes: 10,
            threads: 2,
            learned: true,
        },
    );
    assert_eq!(
        parts(&e),
        vec![
            ("the program", PROGRAM),
            // 2 threads · 2 UAVs · (107320 + 21216)
            ("networks (one copy per worker thread)", 514144),
            // 2 threads · 2 copies · the SAC agent file 53360
            ("checkpoint loading (per worker thread)", 213440),
            ("environments (one per worker thread)", 2 * 1792),
            ("per-episode records", 8 * 17280),
            ("episode summaries", 10 * 4096),
        ]
    );
    // greedy and random only: no networks.
    let e = Estimate::of(
        &tiny(&[]),
        &Workload::Eval {
            episodes: 10,
            threads: 2,
            learned: false,
        },
    );
    assert_eq!(e.total(), PROGRAM + 2 * 1792 + 8 * 17280 + 10 * 4096);
}

#[test]
fn the_paper_literal_config_fits_in_two_gigabytes() {
    // configs/paper_literal.toml: the paper's 256-unit networks and DQN target.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper_literal.toml");
    let cfg = Config::load(Some(&path), &[]).unwrap();
    let e = Estimate::of(
        &cfg,
        &Workload::Train {
            schemes: Scheme::LEARNING.to_vec(),
        },
    );
    let bytes = |what: &str| e.parts.iter().find(|p| p.what == what).unwrap().bytes;
    // U = 4, S = 4·33 = 132: SAC row 2·132 + 2·33 + 3 + 2 = 335 floats, 131072 rows.
    assert_eq!(bytes("SAC/DDPG replays at capacity"), 4 * 131072 * 335 * 4);
    // DQN row 2·13 + 3 = 29.
    assert_eq!(bytes("DQN replays at capacity"), 4 * 131072 * 29 * 4);
    assert_eq!(
        bytes("checkpoint copies of the largest file"),
        3 * 131072 * 335 * 4
    );
    assert!(
        (1_300_000_000..1_500_000_000).contains(&e.total()),
        "{}",
        e.total()
    );
    let limit = 2_000_000_000;
    let train = Workload::Train {
        schemes: Scheme::LEARNING.to_vec(),
    };
    memory::check_against(&cfg, &train, limit, "test").unwrap();
    let eval = Workload::Eval {
        episodes: 10_000,
        threads: 16,
        learned: true,
    };
    memory::check_against(&cfg, &eval, limit, "test").unwrap();
    let simulate = Workload::Simulate {
        episodes: 10_000,
        threads: 16,
    };
    memory::check_against(&cfg, &simulate, limit, "test").unwrap();
}

#[test]
fn a_refusal_names_the_estimate_the_largest_part_and_its_keys() {
    let cfg = tiny(&["sac.hidden=[100000,100000]"]);
    let work = Workload::Train {
        schemes: vec![Scheme::Mahdrl],
    };
    let e = Estimate::of(&cfg, &work);
    let msg = memory::check_against(&cfg, &work, 24_000_000_000, "MemAvailable in /proc/meminfo")
        .unwrap_err()
        .to_string();
    let nets = e.largest().bytes;
    assert_eq!(e.largest().what, "SAC/DDPG networks");
    assert!(
        msg.starts_with(&format!(
            "the run needs an estimated {} of memory, more than the 24.00 GB available \
             (MemAvailable in /proc/meminfo); the largest part is SAC/DDPG networks: {} \
             (from sac.hidden = [100000, 100000], scenario.uavs = 2, scenario.wns = 4)",
            memory::human(e.total()),
            memory::human(nets)
        )),
        "{msg}"
    );
}

#[test]
fn absurd_sizes_saturate_instead_of_overflowing() {
    let big = format!("{}", 1u64 << 62);
    let cfg = tiny(&[
        &format!("scenario.uavs={big}"),
        &format!("scenario.wns={big}"),
        &format!("scenario.slots={big}"),
        &format!("sac.hidden=[{big},{big}]"),
        &format!("sac.buffer={big}"),
    ]);
    for work in [
        Workload::Train {
            schemes: Scheme::LEARNING.to_vec(),
        },
        Workload::Simulate {
            episodes: usize::MAX,
            threads: usize::MAX,
        },
        Workload::Eval {
            episodes: usize::MAX,
            threads: 1,
            learned: true,
        },
    ] {
        let e = Estimate::of(&cfg, &work);
        assert_eq!(e.total(), u128::MAX, "{work:?}");
        let msg = memory::check_against(&cfg, &work, 1 << 40, "test")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("over 3.40e38 bytes"), "{msg}");
    }
}

#[test]
fn meminfo_available_then_total() {
    let text =
        "MemTotal:       24683540 kB\nMemFree:         1000 kB\nMemAvailable:   23593724 kB\n";
    assert_eq!(
        memory::parse_meminfo(text),
        Some((23593724 * 1024, "MemAvailable in /proc/meminfo"))
    );
    let old_kernel = "MemTotal:       2048 kB\nMemFree:         1000 kB\n";
    assert_eq!(
        memory::parse_meminfo(old_kernel),
        Some((2048 * 1024, "MemTotal in /proc/meminfo"))
    );
    assert_eq!(memory::parse_meminfo("nonsense"), None);
}

#[test]
fn human_units() {
    assert_eq!(memory::human(999), "999 bytes");
    assert_eq!(memory::human(1_500), "1.50 kB");
    assert_eq!(memory::human(19_069_568), "19.07 MB");
    assert_eq!(memory::human(1_401_807_616), "1.40 GB");
}

#[test]
fn an_episode_summary_fits_its_allowance() {
    // play_episodes collects Result<PlayedEpisode> and then PlayedEpisode.
    let held =
        std::mem::size_of::<anyhow::Result<PlayedEpisode>>() + std::mem::size_of::<PlayedEpisode>();
    assert!(held as u128 <= memory::EPISODE_SUMMARY_BYTES, "{held}");
}
