"""Model manifests: the shipped files match theirs, a changed file is refused by name."""

import shutil
from pathlib import Path

import pytest
from graspaff_perception.manifest import (
    MANIFEST,
    ModelFileError,
    check_model_file,
    read_manifest,
    write_manifest,
)
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.patches.config import ModelsConfig

MODELS = Path(__file__).resolve().parents[1] / "graspaff_perception" / "models"


@pytest.mark.parametrize("folder", [MODELS, MODELS / "regions_seed1000"])
def test_every_shipped_model_file_matches_its_manifest(folder: Path) -> None:
    doc = read_manifest(folder)
    assert doc is not None and doc["files"]
    for name, entry in doc["files"].items():
        check_model_file(folder / name)
        assert entry["command"].startswith("graspaff task=train_perception")
    listed = set(doc["files"])
    present = {p.name for p in folder.iterdir() if p.suffix in (".pt", ".npz", ".json")}
    assert present - {MANIFEST} == listed


def test_a_changed_model_file_is_refused_naming_it(tmp_path: Path) -> None:
    for name in ("regions_svm.npz", "regions_refine.npz", "regions_context.npz", MANIFEST):
        shutil.copy(MODELS / name, tmp_path / name)
    data = (tmp_path / "regions_refine.npz").read_bytes()
    (tmp_path / "regions_refine.npz").write_bytes(data[:-10] + b"0123456789")
    with pytest.raises(ModelFileError, match=r"regions_refine\.npz: sha256"):
        check_model_file(tmp_path / "regions_refine.npz")
    stage = Patches(
        PatchesConfig(
            models=ModelsConfig(
                model=str(tmp_path / "regions_svm.npz"),
                refiner=str(tmp_path / "regions_refine.npz"),
                context_model=str(tmp_path / "regions_context.npz"),
                more_sets=[],
            )
        )
    )
    assert "regions_refine.npz" in stage.model_error and "does not match" in stage.model_error


def test_a_folder_without_a_manifest_is_read_as_it_is(tmp_path: Path) -> None:
    shutil.copy(MODELS / "regions_svm.npz", tmp_path / "regions_svm.npz")
    check_model_file(tmp_path / "regions_svm.npz")
    written = write_manifest(tmp_path, "graspaff task=train_perception", {"regions_svm.npz"})
    assert read_manifest(tmp_path)["files"]["regions_svm.npz"]["command"] == (  # type: ignore[index]
        "graspaff task=train_perception"
    )
    assert written.name == MANIFEST


@pytest.mark.parametrize("text", ["{not json", '{"format": 2, "files": {}}', "[]"])
def test_an_unreadable_manifest_is_refused_naming_it(tmp_path: Path, text: str) -> None:
    shutil.copy(MODELS / "regions_svm.npz", tmp_path / "regions_svm.npz")
    (tmp_path / MANIFEST).write_text(text)
    with pytest.raises(ModelFileError, match=r"MANIFEST\.json"):
        check_model_file(tmp_path / "regions_svm.npz")
