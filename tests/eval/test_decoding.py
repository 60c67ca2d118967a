"""Decoding settings: the model's catalog [decoding] < a sweep's [decoding] < the command line, used at run time."""

from __future__ import annotations

from pathlib import Path

import pytest

from nlap_local.backends.catalog import parse_entry
from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError
from nlap_local.eval.decoding import merge
from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.sweep import SweepConfig, load_sweep, validate

SHIPPED = Path(__file__).resolve().parents[2] / "models" / "smollm2-135m-instruct-q4_1.toml"
MINE = "my-smollm2"


def user_entry(home: Path, decoding: str) -> Path:
    """A user catalog entry (in $NLAP_HOME/catalog) for the shipped SmolLM2 file, with its own [decoding]."""
    text = SHIPPED.read_text().replace('id = "smollm2-135m-instruct-q4_1"', f'id = "{MINE}"')
    head, _, rest = text.partition("[decoding]\n")
    rest = rest[rest.index("\n[[sources]]"):]
    path = home / "catalog" / f"{MINE}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"{head}[decoding]\n{decoding}\n{rest}")
    return path


def test_each_layer_overrides_the_one_below(nlap_home: Path) -> None:
    user_entry(nlap_home, "max_tokens = 300\ntemperature = 0.5\ntop_k = 40")
    catalog = merge(MINE)
    assert (catalog.max_tokens, catalog.temperature, catalog.top_k, catalog.top_p) == (300, 0.5, 40, 1.0)
    swept = merge(MINE, {"max_tokens": 200, "temperature": None})
    assert (swept.max_tokens, swept.temperature) == (200, 0.5)
    flagged = merge(MINE, {"max_tokens": 200}, {"max_tokens": 100, "temperature": 0.0})
    assert (flagged.max_tokens, flagged.temperature, flagged.top_k) == (100, 0.0, 40)
    assert merge(None).max_tokens == 1024 and merge("oracle").temperature == 0.0  # baselines: the kit's defaults
    with pytest.raises(ConfigError, match="'top_p' must be in"):
        merge(MINE, {"top_p": 0})


def test_a_sweep_asks_the_model_with_its_catalog_settings(nlap_home: Path, tmp_path: Path) -> None:
    user_entry(nlap_home, "max_tokens = 300\ntemperature = 0.5\nseed = 7")
    requests: list[GenerationRequest] = []

    def factory(model: str) -> ScriptedBackend:
        return ScriptedBackend(lambda request: requests.append(request) or "no plan", model_id=model)

    config = validate(SweepConfig(tasks=("rotate",), episodes=1, models=(MINE,), conditions=("cot",),
                                  transcripts=False))
    run_sweep(config, tmp_path / "run", progress=False, factory=factory)
    [request] = requests
    assert (request.sampling.max_tokens, request.sampling.temperature, request.sampling.seed) == (300, 0.5, 7)
    [record] = store_for(tmp_path / "run").load().records
    assert record["decoding"] == {"temperature": 0.5, "top_p": 1.0, "top_k": 0, "max_tokens": 300, "seed": 7}


def test_a_sweep_file_decoding_table(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('models = ["oracle"]\n[decoding]\ntemperature = 0.7\nseed = 3\nmax_tokens = 256\n')
    config = load_sweep(path)
    assert config.decoding == {"temperature": 0.7, "top_p": None, "top_k": None, "max_tokens": 256, "seed": 3}
    path.write_text('models = ["oracle"]\nmax_tokens = 256\n[decoding]\nmax_tokens = 128\n')
    with pytest.raises(ConfigError, match=r"s\.toml:2: 'max_tokens' is given twice"):
        load_sweep(path)
    path.write_text('models = ["oracle"]\n[decoding]\nrepeat_penalty = 1.1\n')
    with pytest.raises(ConfigError, match=r"'decoding\.repeat_penalty' is not a known key"):
        load_sweep(path)


def test_the_catalog_refuses_a_repetition_penalty_no_backend_applies(tmp_path: Path) -> None:
    path = tmp_path / SHIPPED.name
    path.write_text(SHIPPED.read_text().replace("[decoding]\n", "[decoding]\nrepeat_penalty = 1.1\n"))
    with pytest.raises(ConfigError, match=r"repeat_penalty' is not supported"):
        parse_entry(path)
