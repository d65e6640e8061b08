//! docs/detection.md: the calibration claims and the verdicts, against the committed
//! thresholds, detection table and ROC sweep.

use polars::prelude::DataFrame;

use crate::data::*;

/// results/detect/roc.parquet: the κ sweep of sosh_nominal, per scenario.
struct Roc {
    kappa: Vec<f64>,
    scenario: Vec<String>,
    cols: DataFrame,
}

impl Roc {
    fn load() -> Roc {
        let cols = parquet("results/detect/roc.parquet");
        Roc {
            kappa: f64s(&cols, "kappa")
                .into_iter()
                .map(Option::unwrap)
                .collect(),
            scenario: strs(&cols, "scenario"),
            cols,
        }
    }

    /// `(κ, value of col)` of a scenario, in κ order.
    fn series(&self, scenario: &str, col: &str) -> Vec<(f64, f64)> {
        let v = f64s(&self.cols, col);
        let mut s: Vec<(f64, f64)> = (0..self.kappa.len())
            .filter(|&i| self.scenario[i] == scenario)
            .map(|i| (self.kappa[i], v[i].unwrap_or(f64::NAN)))
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(!s.is_empty(), "{scenario}");
        s
    }
}

/// `8.270e-5`, as detection.md prints V values.
fn e3(v: f64) -> String {
    format!("{v:.3e}")
}

#[test]
fn detection_calibration_claims_match_the_committed_thresholds() {
    let t = toml_file("results/thresholds/detect.toml");
    let detect = toml_file("configs/detect.toml");
    let doc = read("docs/detection.md");
    // What `cargo xtask calibrate` printed, from the committed thresholds file.
    let links = at(&t, "link").as_array().unwrap();
    let deltas: Vec<f64> = links.iter().map(|l| num(&l["delta"])).collect();
    let (lo, hi) = (
        deltas.iter().copied().fold(f64::INFINITY, f64::min),
        deltas.iter().copied().fold(0.0, f64::max),
    );
    let kappa = num(at(&t, "kappa"));
    let printed = format!(
        "calibrated {} links of {} ({} predictor, warm-up {}, {} attack-free trials)\n\
         link thresholds at kappa = {kappa}: delta in [{lo:.6}, {hi:.6}]\n\
         in-sample false alarms at kappa = {kappa}: {:.6} per link-step ({} link-steps), {:.6} per agent-step (any link), {:.6} per agent-step (r_i > delta_i)\n\
         wrote results/thresholds/detect.toml\n",
        links.len(),
        at(&t, "experiment").as_str().unwrap(),
        at(&t, "predictor").as_str().unwrap(),
        num(at(&t, "warm_up")),
        num(at(&t, "trials")),
        num(at(&t, "in_sample.per_link_step")),
        num(at(&t, "in_sample.link_steps")),
        num(at(&t, "in_sample.per_agent_step")),
        num(at(&t, "in_sample.agent_sum_per_agent_step")),
    );
    assert!(
        doc.contains(&printed),
        "docs/detection.md: the calibrate output should read\n{printed}"
    );
    // The floor (1e-9); reconnection after 3 agreeing steps.
    assert_eq!(num(at(&t, "floor")), 1e-9);
    assert_eq!(num(at(&detect, "detection.reconnect")), 3.0);
    // The paper's SOSH row replaces agent 2's broadcast from k = 0.
    assert_eq!(
        num(at(&toml_file("configs/paper.toml"), "attack.start")),
        0.0
    );

    // At κ = 3 the observed attack-free rate (0.00540, also in the attack_free table) agrees
    // with the in-sample rate (0.00551); below κ = 3 it is lower, above higher, by more than
    // two binomial standard errors at κ = 2, 2.5, 3.5, 4 and 4.5, not at 5 and 6.
    let roc = Roc::load();
    let observed = roc.series("attack_free", "false_alarms_per_link_step");
    let in_sample = roc.series("attack_free", "in_sample_false_alarms_per_link_step");
    let eval_link_steps = num(at(&detect, "trials"))
        * links.len() as f64
        * (num(at(&detect, "steps")) - num(at(&detect, "detection.warm_up")));
    let cal_link_steps = num(at(&t, "in_sample.link_steps"));
    let mut beyond = Vec::new();
    for ((k, o), (_, i)) in observed.iter().zip(&in_sample) {
        let se = (o / eval_link_steps + i / cal_link_steps).sqrt();
        if (o - i).abs() > 2.0 * se {
            beyond.push(*k);
        }
        if *k < 3.0 {
            assert!(o < i, "{k}");
        } else if *k > 3.0 {
            assert!(o > i, "{k}");
        }
        if *k == 3.0 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.00540".into(), "0.00551".into())
            );
        }
        if *k == 2.0 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.03308".into(), "0.03721".into())
            );
        }
        if *k == 4.5 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.00021".into(), "0.00013".into())
            );
        }
    }
    assert_eq!(beyond, [2.0, 2.5, 3.5, 4.0, 4.5]);
    let d = Detection::load();
    assert_eq!(
        format!(
            "{:.5}",
            d.get("attack_free", "sosh_nominal", "false_alarms_per_link_step")
        ),
        "0.00540"
    );
    // About half a percent of link-steps and two percent of agent-steps exceed r̄ + 3σ, far
    // more than a Gaussian's one-sided 3σ tail (0.00135).
    let per_link = num(at(&t, "in_sample.per_link_step"));
    let per_agent = num(at(&t, "in_sample.per_agent_step"));
    assert!((0.004..0.006).contains(&per_link) && (0.015..0.025).contains(&per_agent));
    assert!(per_link > 2.0 * 0.00135);
}

#[test]
fn detection_verdicts_match_the_committed_results() {
    let roc = Roc::load();
    let d = Detection::load();
    let t = toml_file("results/thresholds/detect.toml");
    let detect = toml_file("configs/detect.toml");
    // Every neighbour flags the bias (k = 50 and k = 20), the two-faced bias and a random
    // attacker at the onset step itself, at every κ of the sweep.
    for s in ["bias_k50", "bias_k20", "two_faced_k50", "bias_random1_k50"] {
        let pairs = roc.series(s, "pairs");
        let detected = roc.series(s, "detected");
        let delay = roc.series(s, "delay_max");
        assert_eq!(pairs.len(), 8, "{s}");
        for i in 0..pairs.len() {
            assert!(pairs[i].1 > 0.0 && detected[i].1 == pairs[i].1, "{s}");
            assert_eq!(delay[i].1, 0.0, "{s} at κ = {}", delay[i].0);
        }
    }
    let start = |label: &str| {
        let sc = at(&detect, "detection.scenario").as_array().unwrap();
        let s = sc
            .iter()
            .find(|s| s["label"].as_str() == Some(label))
            .unwrap();
        num(&s["attack"]["start"])
    };
    assert_eq!(
        (num(at(&detect, "attack.start")), start("bias_k20")),
        (50.0, 20.0)
    );
    assert_eq!(start("frozen_k20"), 20.0);
    // The ramp is detected later as κ grows.
    let ramp = roc.series("ramp_k50", "delay_mean");
    assert!(ramp.windows(2).all(|w| w[1].1 > w[0].1), "{ramp:?}");
    // The frozen value is mostly never detected (at most 10% of pairs) and does little harm
    // (V∞ without mitigation within 10% of the attack-free one); replay is detected in most
    // pairs at every κ.
    let frac = |s: &str| -> Vec<f64> {
        roc.series(s, "detected")
            .iter()
            .zip(roc.series(s, "pairs"))
            .map(|(d, p)| d.1 / p.1)
            .collect()
    };
    assert!(frac("frozen_k20").iter().all(|&f| f <= 0.1));
    assert!(frac("replay_k50").iter().all(|&f| f > 0.5));
    let free = d.get("attack_free", "none", "Vinf");
    assert_eq!(e3(free), "5.757e-5");
    assert!(d.get("frozen_k20", "none", "Vinf") <= 1.1 * free);
    // The delay-0 "detections" of the ramp (8/400) and of the frozen value (4/400) at κ = 3.
    let ev = parquet("results/detect/detection_events.parquet");
    let (sc, me) = (strs(&ev, "scenario"), strs(&ev, "method"));
    let (onset, at_k) = (f64s(&ev, "onset"), f64s(&ev, "detected_at"));
    for (s, count) in [("ramp_k50", 8), ("frozen_k20", 4)] {
        let rows: Vec<usize> = (0..ev.height())
            .filter(|&i| sc[i] == s && me[i] == "sosh_nominal")
            .collect();
        assert_eq!(rows.len(), 400, "{s}");
        let zero = rows
            .iter()
            .filter(|&&i| at_k[i].is_some() && at_k[i] == onset[i])
            .count();
        assert_eq!(zero, count, "{s}");
        assert_eq!(
            d.get(s, "sosh_nominal", "within_one_step"),
            count as f64,
            "{s}"
        );
    }
    // The ramp's first-step offset 0.002·√2 ≈ 0.003 is far below every δ (0.041 and more).
    let sc_ramp = at(&detect, "detection.scenario")
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["label"].as_str() == Some("ramp_k50"))
        .unwrap();
    let v = nums(&sc_ramp["attack"]["vector"]);
    assert_eq!(v, [0.002, 0.002]);
    let offset = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert_eq!(format!("{offset:.3}"), "0.003");
    let min_delta = at(&t, "link")
        .as_array()
        .unwrap()
        .iter()
        .map(|l| num(&l["delta"]))
        .fold(f64::INFINITY, f64::min);
    assert!(min_delta >= 0.041 && offset < min_delta / 10.0);

    // Second order never beats first order with the same window and horizon.
    for s in d.scenarios() {
        for (second, first) in [
            ("sosh_taylor2", "sosh_taylor1"),
            ("sosh_taylor2_w10_h10", "sosh_taylor1_w10_h10"),
            ("sosh_taylor2_fd", "sosh_taylor1_fd"),
        ] {
            assert!(
                d.get(&s, second, "Vinf") >= d.get(&s, first, "Vinf"),
                "{s}: {second}"
            );
        }
    }
    let v = |s: &str, m: &str| d.get(s, m, "Vinf");
    let v100 = |s: &str, m: &str| d.get(s, m, "V100");
    let none_bias = v("bias_k50", "none");
    // Literal reading: after the k = 50 bias first order stays near the noise floor (within
    // a factor 1.5 of the attack-free V∞ without mitigation), second order drifts.
    assert_eq!(e3(v("bias_k50", "sosh_taylor1")), "8.270e-5");
    assert!(v("bias_k50", "sosh_taylor1") < 1.5 * free);
    assert_eq!(e3(v100("bias_k50", "sosh_taylor2")), "4.044e-3");
    assert_eq!(e3(v("bias_k50", "sosh_taylor2")), "7.855e-2");
    assert!(v("bias_k50", "sosh_taylor2") > v100("bias_k50", "sosh_taylor2"));
    // Mid-transient (k = 20) both fail: worse than no mitigation.
    assert_eq!(e3(v("bias_k20", "sosh_taylor2")), "3.223e4");
    assert_eq!(e3(v("bias_k20", "sosh_taylor1")), "1.058e2");
    for m in ["sosh_taylor2", "sosh_taylor1"] {
        assert!(v("bias_k20", m) > v("bias_k20", "none"), "{m}");
    }
    // Minimal windows: both fail after the k = 50 bias; second order also attack-free.
    assert_eq!(e3(v("bias_k50", "sosh_taylor2_fd")), "1.588e7");
    for m in ["sosh_taylor2_fd", "sosh_taylor1_fd"] {
        assert!(v("bias_k50", m) > none_bias, "{m}");
    }
    assert!(v("attack_free", "sosh_taylor2_fd") > 1e3 * free);
    // Bounded: at the noise floor after the k = 50 bias (within 20% of the attack-free V∞
    // without mitigation), beside the nominal rollout and below the paper's oracle row.
    let b = "sosh_taylor2_w10_h10";
    assert_eq!(e3(v("bias_k50", b)), "6.344e-5");
    assert!(v("bias_k50", b) < 1.2 * free);
    assert_eq!(e3(v("bias_k50", "sosh_nominal")), "6.065e-5");
    assert_eq!(e3(v("bias_k50", "sosh_oracle")), "2.505e-4");
    assert!(v("bias_k50", b) < v("bias_k50", "sosh_oracle"));
    assert_eq!(e3(v("bias_k20", b)), "2.469e-3");
    assert_eq!(e3(v("bias_k20", "sosh_taylor1_w10_h10")), "7.175e-5");
    // Under the ramp, detected after about 25 steps, it ends at V∞ = 4.580, worse than no
    // mitigation.
    let delay = d.get("ramp_k50", b, "delay_mean");
    assert!((22.5..27.5).contains(&delay), "{delay}");
    assert_eq!(format!("{:.3}", v("ramp_k50", b)), "4.580");
    assert!(v("ramp_k50", b) > v("ramp_k50", "none"));
    // The nominal rollout is at the noise floor in every scenario (within 20% of the
    // attack-free V∞ without mitigation) and below the oracle f(x) run with detection.
    for s in d.scenarios() {
        assert!(v(&s, "sosh_nominal") < 1.2 * free, "{s}");
        assert!(v(&s, "sosh_nominal") < v(&s, "sosh_detect_oracle"), "{s}");
    }
    // The translation test the page names shifts by [7, −3] and bounds the others by 1e-9.
    let sim_test = read("crates/sim/tests/detection.rs");
    assert!(sim_test.contains("[7.0, -3.0]") && sim_test.contains("worst < 1e-9"));
}
