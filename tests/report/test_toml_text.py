import tomllib

from ugvnet.estimation.config import TrackingConfig, load_tracking_config
from ugvnet.experiments.config import build_campaign, load_campaign
from ugvnet.report.toml_text import to_toml


def test_campaign_configuration_round_trips_through_toml() -> None:
    campaign = load_campaign("quick")
    data = campaign.file_dict()
    text = to_toml(data)
    assert "[channel]" in text and "{" not in text  # tables, not a dict repr
    assert "\n[sweep]\nnodes = [50, 75, 100, 125]\n" in text
    parsed = tomllib.loads(text)
    # None values are comments (TOML has no null): the model's default applies again.
    assert build_campaign(parsed) == campaign


def test_tracking_configuration_round_trips_and_unset_keys_are_comments() -> None:
    cfg = load_tracking_config(None, "random-truth", seed=11)
    text = to_toml(cfg.model_dump(mode="json"))
    assert "# truth_sigma_w: not set" in text
    assert TrackingConfig(**tomllib.loads(text)) == cfg
    paper = load_tracking_config(None, "paper")
    assert tomllib.loads(to_toml(paper.model_dump(mode="json")))["truth_sigma_w"] == 0.0
    assert 'stations = "default"' in text


def test_a_matrix_is_written_one_row_per_line() -> None:
    text = to_toml({"P0": [[1.0, 0.0], [0.0, 2.0]]})
    assert text == "P0 = [\n    [1.0, 0.0],\n    [0.0, 2.0],\n]\n"
    assert tomllib.loads(text) == {"P0": [[1.0, 0.0], [0.0, 2.0]]}
