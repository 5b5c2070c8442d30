"""Campaign kinds: a preset's [montecarlo] kind picks its trial, summary, report and console lines."""
import pytest

from stereonav.montecarlo.kinds import KINDS, campaign_kind, resolve
from stereonav.sim.scenario import PresetError, load_preset


def test_debris_kind_functions_resolve_and_are_the_debris_ones():
    from stereonav.montecarlo import report, summary, trials

    k = campaign_kind(load_preset("debris-approach"))
    assert k.name == "debris"
    assert resolve(k.trial) is trials.debris_trial
    assert resolve(k.summary) is summary.build_summary
    assert resolve(k.report) is report.write_report
    assert resolve(k.lines) is summary.summary_lines


def test_unknown_kind_is_refused_by_the_preset_and_the_registry():
    with pytest.raises(PresetError, match="kind"):
        load_preset("debris-approach", {"montecarlo.kind": "nonsense"})
    with pytest.raises(ValueError, match="not a campaign kind"):
        campaign_kind({"montecarlo": {"kind": "nonsense"}})


@pytest.mark.parametrize("spec, msg", [("no_colon", "module:function"),
                                       ("stereonav.no_such_module:f", "cannot import"),
                                       ("stereonav.montecarlo.kinds:no_such_fn", "has no function")])
def test_resolve_gives_a_clear_error(spec, msg):
    with pytest.raises(ValueError, match=msg):
        resolve(spec)


def test_every_kind_names_four_distinct_functions():
    for k in KINDS.values():
        specs = (k.trial, k.summary, k.report, k.lines)
        assert len(set(specs)) == 4 and all(":" in s for s in specs)
