"""The fault campaign's cases (`plugwork bench faults`), each with bounds that have margin:
through SOEM and the emulator on a veth pair (CI runs as root). The emulated twin runs in
lockstep: a busy machine's stalls would otherwise move the arm (`bench faults` runs it on
the wall clock, as hardware)."""

import pytest

from plugwork.app.netns import skip_reason
from plugwork.bench import faults

pytestmark = [pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or ""), pytest.mark.slow]


def _v(figures, key):
    return figures[key][0]


def test_frame_loss_never_gives_a_wrong_tree(catalog):
    f = faults.case_loss(catalog, "arm4_pen", 5)
    for loss in (1, 5, 10, 20):
        assert _v(f, f"loss{loss}_wrong") == 0
    assert _v(f, "loss5_right") == "5/5" and _v(f, "loss5_median_s") < 3  # target 1 s; measured ~0.2 s
    assert _v(f, "loss20_right") in ("4/5", "5/5")  # right or a clear error; measured 20/20


def test_hot_plug_through_soem_moves_the_arm_by_a_fraction_of_the_target(catalog):
    f = faults.case_hotplug(catalog, "arm4_pen", lockstep=True)
    for name in ("insert", "unplug"):
        assert _v(f, f"hotplug_{name}_state") == "recovered"
        # the targets; measured ~0.1-0.2 mrad and ~0.2-0.3 mm idle, 1.2 mrad and 0.9 mm with both cores busy
        assert _v(f, f"hotplug_{name}_joint_mrad") < 2.0
        assert _v(f, f"hotplug_{name}_tip_mm") < 1.0
    assert _v(f, "hotplug_files") == "whole"


def test_a_pulled_cable_holds_names_the_port_and_recovers_when_put_back(catalog):
    f = faults.case_cable(catalog, "arm4_pen", lockstep=True)
    assert _v(f, "cable_pull_message") == "slave 4 (link_straight, serial 1004) port 2: link down, 4 slaves gone"
    assert _v(f, "cable_pull_joint_mrad") < 2.0  # the target; measured 0.2 (1.0 once, with both cores busy)
    assert _v(f, "cable_back_state") == "recovered" and _v(f, "cable_back_recovery_s") < 3  # target 1; measured ~0.3
    assert _v(f, "cable_files") == "whole"


def test_power_cycle_and_a_slave_stuck_below_op(catalog):
    f = faults.case_power_and_stuck(catalog, "arm4_pen", lockstep=True)
    assert _v(f, "power_cycle_state") == "recovered" and _v(f, "power_cycle_stale_cycles") > 0
    assert _v(f, "power_cycle_joint_mrad") < 1.0
    assert "slave 5 (joint_elbow_m) in SAFE-OP, AL status code 0x001B" in _v(f, "stuck_message")
    assert _v(f, "stuck_held_joint_mrad") < 1.0 and _v(f, "stuck_after_state") == "recovered"
    assert _v(f, "power_files") == "whole"


def test_wrong_counters_and_late_frames_are_held_for(catalog):
    f = faults.case_frames(catalog, "arm4_pen", lockstep=True)
    assert 10 < _v(f, "bad_wkc_2_stale_cycles") < 150  # ~2 % of ~2000 cycles
    for name in ("bad_wkc_2", "late_2"):
        assert _v(f, f"{name}_state") == "recovered" and _v(f, f"{name}_joint_mrad") < 1.0
    assert _v(f, "frames_files") == "whole"


def test_changes_in_quick_succession_end_in_the_model_of_the_final_bus(catalog):
    f = faults.case_changes(catalog, "arm4_pen", lockstep=True)
    assert _v(f, "two_changes_model_matches_bus") == "yes"
    assert _v(f, "change_during_rediscovery_model_matches_bus") == "yes"
    assert _v(f, "changes_files") == "whole"


def test_an_unknown_module_live_then_its_description_broken_then_fixed(catalog):
    f = faults.case_unknown(catalog, "arm4_pen", lockstep=True)
    assert _v(f, "unknown_state") == "held" and _v(f, "unknown_old_model_current") == "yes"
    assert "port 2: link up, 1 slave more" in _v(f, "unknown_message")
    assert "unknown module joint id=9" in _v(f, "unknown_message")
    assert _v(f, "unknown_held_joint_mrad") < 1.0
    # a catalog file that fails validation: held, the file and field named, the old model kept
    assert "mystery_joint.yaml: joint.gear_ratio: Input should be greater than 0" in _v(f, "catalog_invalid_message")
    assert _v(f, "catalog_invalid_old_model_current") == "yes"
    assert _v(f, "catalog_fixed_recovery_s") < 3 and _v(f, "unknown_files") == "whole"


def test_the_campaign_on_cia402_drives_a_hot_plug_and_a_pulled_cable(catalog):
    """arm4_cia402: the same bounds as the plugwork-layout arm; each change sets the drives up
    again (mapping, clocks, state machine), so it takes longer (measured ~0.9 s, 1.2 s back)."""
    f = faults.case_hotplug(catalog, "arm4_cia402", lockstep=True)
    for name in ("insert", "unplug"):
        assert _v(f, f"hotplug_{name}_state") == "recovered"
        assert _v(f, f"hotplug_{name}_joint_mrad") < 1.0 and _v(f, f"hotplug_{name}_tip_mm") < 0.7
    assert _v(f, "hotplug_files") == "whole"
    f = faults.case_cable(catalog, "arm4_cia402", lockstep=True)
    assert _v(f, "cable_pull_message") == "slave 4 (link_straight, serial 1004) port 2: link down, 4 slaves gone"
    assert _v(f, "cable_pull_joint_mrad") < 2.0 and _v(f, "cable_back_state") == "recovered"
