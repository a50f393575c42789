"""Session fixtures for the hardening tests: one tiny collection and one tiny model, built once."""
from pathlib import Path

import pytest

from tiny import tiny_collection as build_collection
from tiny import train_tiny


@pytest.fixture(scope="session")
def tiny_collection(tmp_path_factory) -> Path:
    """A finished `collect` folder: one run on each of TINY_TRACKS (three of the four RFS training roads), default config, seed 0."""
    return build_collection(tmp_path_factory.mktemp("tiny") / "collect")


@pytest.fixture(scope="session")
def tiny_model(tiny_collection, tmp_path_factory) -> Path:
    """A 2-member TDNN model directory (default features, horizon 4 ticks) trained on `tiny_collection`."""
    return train_tiny(tiny_collection, tmp_path_factory.mktemp("tiny_model") / "tdnn")
