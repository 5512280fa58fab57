import re

from report_browser import chromium_image_check

from ugvnet.experiments import synthetic
from ugvnet.experiments.expand import expand
from ugvnet.experiments.runner import run_campaign
from ugvnet.experiments.store import ResultStore
from ugvnet.report.aggregate import build_table
from ugvnet.report.campaign_report import network_claims, write_campaign_report
from ugvnet.report.verdicts import PAPER_PDR_GAIN, NumericClaim, numeric_verdict

EXPECTED_FIGURES = [f"Fig. {n}:" for n in range(7, 15)] + [
    "Average PDR against N",
    "Average end-to-end delay excluding route discovery against N",
    "divided by its reachability bound",
    "Relative difference mean(LocPred) / mean(AODV) - 1",
]


def _as_aodv(spec):
    """The same run with protocol aodv (same seeds, same everything else)."""
    protocol = spec.config.protocol.model_copy(update={"name": "aodv"})
    return spec.model_copy(update={"config": spec.config.model_copy(update={"protocol": protocol})})


def _table(campaign, folder):
    with ResultStore.open_existing(folder) as store:
        recs = store.records()
    s = campaign.sweep
    return build_table(recs, campaign.sizes, s.distributions, s.pairs, campaign.protocols)


def test_report_embeds_every_figure_and_table(paper_shaped_campaign, tmp_path) -> None:
    run_campaign(paper_shaped_campaign, tmp_path)
    index = write_campaign_report(paper_shaped_campaign, tmp_path)
    page = index.read_text()
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", page)
    for expected in EXPECTED_FIGURES:
        assert any(expected in c for c in captions), expected
    assert page.count('src="data:image/png;base64,') == len(captions) == 12
    assert "http://" not in page and "https://" not in page  # self-contained
    for title in ("Average PDR", "reachability bound", "Campaign configuration", "Runs, seeds"):
        assert title in page
    assert page.count("<tr>") > len(expand(paper_shaped_campaign))  # runs table has every run
    assert chromium_image_check(index) == "images 12/12"


def test_verdicts_follow_the_measured_numbers(paper_shaped_campaign, tmp_path, monkeypatch) -> None:
    run_campaign(paper_shaped_campaign, tmp_path / "a")
    table = _table(paper_shaped_campaign, tmp_path / "a")
    claims = {c.claim: c for c in network_claims(table)}
    pdr_row = claims["AODV-LocPred: mean PDR is about 8 % higher than AODV's"]
    expected = numeric_verdict(
        NumericClaim.approximately("", PAPER_PDR_GAIN), table.relative("pdr", "locpred")
    )
    assert pdr_row.verdict == expected

    # The same campaign where LocPred loses 30 % of the packets: the verdict must flip.
    real = synthetic.run

    def worse(spec):
        m = real(spec)
        if spec.protocol != "aodv":
            m["pdr"] = 0.7 * real(_as_aodv(spec))["pdr"]
        return m

    monkeypatch.setattr(synthetic, "run", worse)
    run_campaign(paper_shaped_campaign, tmp_path / "b")
    claims_b = {c.claim: c for c in network_claims(_table(paper_shaped_campaign, tmp_path / "b"))}
    assert claims_b[pdr_row.claim].verdict == "not reproduced"
    assert "-30.0 %" in claims_b[pdr_row.claim].measured


def test_an_estimate_outside_the_band_is_the_same_direction_at_a_different_size(
    paper_shaped_campaign, tmp_path, monkeypatch
) -> None:
    real = synthetic.run

    def doubled_delay(spec):
        m = real(spec)
        if spec.protocol != "aodv":
            base = real(_as_aodv(spec))
            m["delay_ms_mean_excl_discovery"] = 2.0 * base["delay_ms_mean_excl_discovery"]
            m["pdr"] = base["pdr"] * (1 + PAPER_PDR_GAIN)  # exactly the claimed gain
        return m

    monkeypatch.setattr(synthetic, "run", doubled_delay)
    run_campaign(paper_shaped_campaign, tmp_path)
    claims = {c.claim: c for c in network_claims(_table(paper_shaped_campaign, tmp_path))}
    delay = claims["AODV-LocPred: mean E2E delay (excl. discovery) is about 5 % higher than AODV's"]
    assert "+100.0 %" in delay.measured
    assert delay.verdict == "same direction, different size"
    pdr = claims["AODV-LocPred: mean PDR is about 8 % higher than AODV's"]
    assert pdr.verdict == "reproduced"


def test_a_run_that_sent_nothing_has_no_pdr(tmp_path) -> None:
    import numpy as np

    from ugvnet.experiments.code_identity import current_code
    from ugvnet.report.campaign_report import fmt_ci

    with ResultStore(tmp_path) as store:
        for pair, sent in ((0, 0), (1, 10)):
            store.put(
                run_id=f"r{pair}",
                campaign="c",
                coordinates=(50, 0, pair, "aodv"),
                seed=1,
                config={},
                status="ok",
                metrics={"pdr": 0.0 if sent == 0 else 0.5, "sent": sent},
                error=None,
                duration_s=0.0,
                code=current_code(),
            )
        records = store.records()
    table = build_table(records, [50], 1, 2, ["aodv"])
    pdr = table.metric("pdr", "aodv", 50)[0]
    assert np.isnan(pdr[0]) and pdr[1] == 0.5  # undefined, not 0
    assert fmt_ci(table.mean_ci("delay_ms", "aodv", 50)) == "–"  # no data at all
