"""The bad-input corpus: every entry point given malformed input fails with one clear line
naming the file (or the field) and the item, or skips it with a counted warning.

Sections: COCO, unripe detections, VIA, lab ProMP files, ``Scene``, config files and
``--set`` overrides, checkpoints, simulation inputs, and the command-line tools' arguments.
Each case states the exception and a phrase its message must hold; ``_one_line`` checks the
message is one line (no traceback text, no TensorStore spec).
"""

from __future__ import annotations

import copy
import json
import math
import pathlib

import numpy as np
import pytest

from jaxpick.data import (OCCLUSION_NAMES, DatasetError, DatasetWarning, Scene, load_coco,
                          load_unripe, load_via)


def _one_line(e: BaseException, *needles: str) -> str:
  text = str(e.value if hasattr(e, "value") else e)
  assert "\n" not in text and len(text) < 600, text
  assert "Traceback" not in text and "tensorstore" not in text.lower(), text
  for n in needles:
    assert n in text, (n, text)
  return text


class New(tuple):
  """An edit's result that replaces the whole document (``New([doc])``)."""


def _doc(d, out):
  return out[0] if isinstance(out, New) else d


def _write(tmp_path, obj, name="f.json"):
  p = tmp_path / name
  p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
  return p


# ------------------------------------------------------------------------------------ COCO

def _coco():
  return {"categories": [{"id": i, "name": n} for i, n in enumerate(OCCLUSION_NAMES)],
          "images": [{"id": 1, "file_name": "a.png", "width": 1280, "height": 720}],
          "annotations": [
              {"id": 10, "image_id": 1, "bbox": [100, 100, 50, 50], "category_id": 3,
               "caption": 1},
              {"id": 11, "image_id": 1, "bbox": [300, 100, 50, 50], "category_id": 0,
               "caption": 2}]}


def _img(d):
  return d["images"][0]


def _ann(d, i=0):
  return d["annotations"][i]


COCO_CASES = {
    "top level a list": (lambda d: New([[d]]), "expected a COCO object"),
    "no images key": (lambda d: d.pop("images"), "missing key 'images'"),
    "no annotations key": (lambda d: d.pop("annotations"), "missing key 'annotations'"),
    "images not a list": (lambda d: d.update(images={}), "must be lists"),
    "no images": (lambda d: d.update(images=[], annotations=[]), "lists no images"),
    "image id missing": (lambda d: _img(d).pop("id"), "missing key 'id'"),
    "image id a word": (lambda d: _img(d).update(id="one"), "id must be an integer"),
    "file name empty": (lambda d: _img(d).update(file_name=""), "file_name must be"),
    "file name a number": (lambda d: _img(d).update(file_name=3), "file_name must be"),
    "width zero": (lambda d: _img(d).update(width=0), "must be positive"),
    "width negative": (lambda d: _img(d).update(width=-5), "must be positive"),
    "width 1e12": (lambda d: _img(d).update(width=1e12), "exceeds the largest"),
    "width fractional": (lambda d: _img(d).update(width=12.5), "whole pixels"),
    "width a string": (lambda d: _img(d).update(width="wide"), "width must be a number"),
    "width a bool": (lambda d: _img(d).update(width=True), "width must be a number"),
    "height missing": (lambda d: _img(d).pop("height"), "missing key 'height'"),
    "duplicate image id": (lambda d: d["images"].append(dict(_img(d), file_name="b.png")),
                           "duplicate image id"),
    "duplicate file name": (lambda d: d["images"].append(dict(_img(d), id=2)),
                            "duplicate file name"),
    "bbox three numbers": (lambda d: _ann(d).update(bbox=[1, 2, 3]), "list of 4 numbers"),
    "bbox a string": (lambda d: _ann(d).update(bbox="1,2,3,4"), "list of 4 numbers"),
    "bbox with a word": (lambda d: _ann(d).update(bbox=[1, "x", 3, 4]), "bbox[1] must be"),
    "bbox zero width": (lambda d: _ann(d).update(bbox=[1, 2, 0, 4]), "must be positive"),
    "bbox far outside": (lambda d: _ann(d).update(bbox=[5000, 2, 10, 10]), "far outside"),
    "annotation of a missing image": (lambda d: _ann(d).update(image_id=99),
                                      "is not in 'images'"),
    "duplicate annotation id": (lambda d: _ann(d, 1).update(id=10), "duplicate annotation"),
    "unknown category": (lambda d: _ann(d).update(category_id=7), "unknown category_id 7"),
    "unknown category name": (lambda d: d["categories"][0].update(name="hidden"),
                              "unknown occlusion name"),
    "duplicate category id": (lambda d: d["categories"][1].update(id=0),
                              "duplicate category id"),
    "order labels repeat": (lambda d: _ann(d, 1).update(caption=1), "not a permutation"),
    "order label a word": (lambda d: _ann(d).update(caption="first"), "must be an integer"),
    "order given for one berry only": (lambda d: _ann(d, 1).pop("caption"),
                                       "order labels are given for some"),
}


@pytest.mark.parametrize("case", sorted(COCO_CASES))
def test_coco(tmp_path, case):
  edit, needle = COCO_CASES[case]
  d = _coco()
  out = edit(d)
  p = _write(tmp_path, _doc(d, out))
  with pytest.raises(DatasetError) as e:
    load_coco(p)
  _one_line(e, str(p), needle)


@pytest.mark.parametrize("text,needle", [
    ("{", "malformed JSON"), ("", "malformed JSON"), ("\xff\xfe garbage", "malformed JSON"),
], ids=["truncated", "empty", "binary"])
def test_coco_unreadable(tmp_path, text, needle):
  p = tmp_path / "f.json"
  p.write_bytes(text.encode("latin-1"))
  with pytest.raises(DatasetError) as e:
    load_coco(p)
  _one_line(e, str(p), needle)


def test_coco_missing_file(tmp_path):
  with pytest.raises(DatasetError) as e:
    load_coco(tmp_path / "nope.json")
  _one_line(e, "nope.json", "not found")


def test_coco_skips_trivial_images_with_a_count(tmp_path):
  d = _coco()
  d["images"].append({"id": 2, "file_name": "b.png", "width": 1280, "height": 720})
  with pytest.warns(DatasetWarning, match="skipped 1 of 2 images"):
    assert len(load_coco(_write(tmp_path, d))) == 1


UNRIPE_CASES = {
    "not a list": ({"a.png": []}, "expected a list"),
    "no file_name": ([{"bboxes": []}], "missing key 'file_name'"),
    "no bboxes": ([{"file_name": "a.png"}], "missing key 'bboxes'"),
    "bboxes a dict": ([{"file_name": "a.png", "bboxes": {}}], "bboxes must be a list"),
    "box of 3": ([{"file_name": "a.png", "bboxes": [[1, 2, 3]]}], "expected [x1, y1, x2, y2]"),
    "empty box": ([{"file_name": "a.png", "bboxes": [[5, 5, 5, 9]]}], "empty box"),
    "nan box": ('[{"file_name": "a.png", "bboxes": [[1, 2, NaN, 9]]}]', "must be finite"),
    "listed twice": ([{"file_name": "a.png", "bboxes": []}] * 2, "listed twice"),
}


@pytest.mark.parametrize("case", sorted(UNRIPE_CASES))
def test_unripe(tmp_path, case):
  obj, needle = UNRIPE_CASES[case]
  p = _write(tmp_path, obj, "unripe.json")
  with pytest.raises(DatasetError) as e:
    load_unripe(p)
  _one_line(e, str(p), needle)


def test_unripe_box_outside_its_image(tmp_path):
  p = _write(tmp_path, _coco())
  u = _write(tmp_path, [{"file_name": "a.png", "bboxes": [[9000, 1, 9100, 50]]}], "u.json")
  with pytest.raises(DatasetError) as e:
    load_coco(p, u)
  _one_line(e, "u.json", "a.png", "far outside")


# ------------------------------------------------------------------------------------- VIA

def _via():
  regs = [{"shape_attributes": {"name": "rect", "x": 10 + 100 * i, "y": 20, "width": 50,
                                "height": 60},
           "region_attributes": {"scheduling": str(i + 1), "occlusion": "neither"}}
          for i in range(2)]
  return {"1.png12345": {"filename": "1.png", "size": 12345, "regions": regs,
                         "file_attributes": {"width": "1280", "height": "720"}}}


def _e(d):
  return d["1.png12345"]


def _r(d, i=0):
  return d["1.png12345"]["regions"][i]


VIA_CASES = {
    "top level a list": (lambda d: New([[d]]), "expected a VIA object"),
    "empty object": (lambda d: New([{}]), "lists no images"),
    "empty project": (lambda d: New([{"_via_img_metadata": {}}]), "lists no images"),
    "entry not an object": (lambda d: New([{"k": 3}]), "expected a JSON object"),
    "no filename": (lambda d: _e(d).pop("filename"), "missing key 'filename'"),
    "filename empty": (lambda d: _e(d).update(filename=""), "filename must be"),
    "no regions": (lambda d: _e(d).pop("regions"), "missing key 'regions'"),
    "regions a string": (lambda d: _e(d).update(regions="none"), "regions must be a list"),
    "VIA 1 regions with word keys": (
        lambda d: _e(d).update(regions={"a": _r(d), "b": _r(d, 1)}), "keyed by region indices"),
    "width 1e12": (lambda d: _e(d)["file_attributes"].update(width="1000000000000"),
                   "exceeds the largest"),
    "width a word": (lambda d: _e(d)["file_attributes"].update(width="wide"),
                     "width must be an integer"),
    "width zero": (lambda d: _e(d)["file_attributes"].update(width="0"), "must be positive"),
    "circle region": (lambda d: _r(d)["shape_attributes"].update(name="circle"),
                      "unsupported region shape"),
    "rect without x": (lambda d: _r(d)["shape_attributes"].pop("x"), "missing key 'x'"),
    "rect x a word": (lambda d: _r(d)["shape_attributes"].update(x="left"), "x must be a number"),
    "rect far outside": (lambda d: _r(d)["shape_attributes"].update(x=99999), "far outside"),
    "polygon of unequal lists": (
        lambda d: _r(d).update(shape_attributes={"name": "polygon", "all_points_x": [1, 2],
                                                 "all_points_y": [1]}), "polygon needs"),
    "attributes a list": (lambda d: _r(d).update(region_attributes=[1]),
                          "region_attributes must be"),
    "ripe without occlusion": (lambda d: _r(d)["region_attributes"].pop("occlusion"),
                               "without an 'occlusion'"),
    "unknown occlusion": (lambda d: _r(d)["region_attributes"].update(occlusion="behind"),
                          "unknown occlusion name"),
    "two occlusion boxes ticked": (
        lambda d: _r(d)["region_attributes"].update(occlusion={"occluded": True,
                                                               "neither": True}),
        "exactly one option"),
    "ripeness a word": (lambda d: _r(d)["region_attributes"].update(ripeness="green"),
                        "ripeness must be"),
    "scheduling a word": (lambda d: _r(d)["region_attributes"].update(scheduling="first"),
                          "scheduling must be an integer"),
    "scheduling repeats": (lambda d: _r(d, 1)["region_attributes"].update(scheduling="1"),
                           "not a permutation"),
    "listed twice": (lambda d: d.update({"dup": copy.deepcopy(_e(d))}), "listed twice"),
}


@pytest.mark.parametrize("case", sorted(VIA_CASES))
def test_via(tmp_path, case):
  edit, needle = VIA_CASES[case]
  d = _via()
  out = edit(d)
  p = _write(tmp_path, _doc(d, out))
  with pytest.raises(DatasetError) as e:
    load_via(p)
  _one_line(e, str(p), needle)


def test_via_unreadable_image_for_its_size(tmp_path):
  d = _via()
  del _e(d)["file_attributes"]
  (tmp_path / "img").mkdir()
  (tmp_path / "img" / "1.png").write_bytes(b"not a png")
  with pytest.raises(DatasetError) as e:
    load_via(_write(tmp_path, d), image_dir=tmp_path / "img")
  _one_line(e, "1.png", "cannot read the image")


# ----------------------------------------------------------------------------- lab ProMPs

def _promp_entries(rng=None):
  from jaxpick.promp import PANDA_Q_MAX, PANDA_Q_MIN
  rng = rng or np.random.default_rng(0)
  out = []
  for d in range(7):
    v = rng.normal(size=8)
    mid = (PANDA_Q_MIN[d] + PANDA_Q_MAX[d]) / 2
    out.append({"mean_vector": [float(mid) + 0.01 * k for k in range(8)],
                "covariance_vector": [0.01] + list(v / np.linalg.norm(v))})
  return out


def _set(i, key, value):
  def edit(e):
    e[i][key] = value
  return edit


def _set_item(i, key, j, value):
  def edit(e):
    e[i][key][j] = value
  return edit


PROMP_CASES = {
    "top level a dict": (lambda e: New([{"dofs": e}]), "top level is dict"),
    "empty list": (lambda e: New([[]]), "0 entries, expected 7"),
    "six DoFs": (lambda e: New([e[:6]]), "6 entries, expected 7"),
    "entry a number": (lambda e: New([[3] + e[1:]]), "DoF 1: not a dict"),
    "no mean_vector": (lambda e: e[0].pop("mean_vector"), "DoF 1: not a dict"),
    "mean a string": (_set(0, "mean_vector", "0.1 0.2"), "mean_vector is str"),
    "mean of strings": (_set_item(1, "mean_vector", 0, "0.1"), "DoF 2: mean_vector [0]"),
    "mean of booleans": (_set_item(1, "mean_vector", 3, True), "DoF 2: mean_vector [3]"),
    "mean nested list": (_set_item(2, "mean_vector", 0, [0.1, 0.2]), "DoF 3: mean_vector [0]"),
    "mean null": (_set_item(2, "mean_vector", 0, None), "DoF 3: mean_vector [0]"),
    "mean 1e300": (_set_item(3, "mean_vector", 0, 1e300), "beyond +-1e+06"),
    "mean too short": (lambda e: e[4]["mean_vector"].pop(), "mean_vector has 7 values"),
    "cov too long": (lambda e: e[4]["covariance_vector"].append(0.0),
                     "covariance_vector has 10 values"),
    "negative s1": (_set_item(5, "covariance_vector", 0, -1.0), "negative singular value"),
    "non-unit v1": (_set_item(5, "covariance_vector", 1, 7.0), "v1 has norm"),
    "v1 of a string": (_set_item(5, "covariance_vector", 2, "x"), "covariance_vector [2]"),
    "identical DoFs": (lambda e: New([[copy.deepcopy(e[0]) for _ in range(7)]]),
                       "identical weights"),
    "mean far outside the joint range": (
        lambda e: e[0].update(mean_vector=[10.0] * 8), "far outside the joint range"),
}


@pytest.mark.parametrize("case", sorted(PROMP_CASES))
def test_lab_promp_file(tmp_path, case):
  from jaxpick.promp import CorruptProMPError, read_lab_promp
  edit, needle = PROMP_CASES[case]
  e = _promp_entries()
  out = edit(e)
  p = _write(tmp_path, _doc(e, out), "3.json")
  with pytest.raises(CorruptProMPError) as err:
    read_lab_promp(p, space="joint")
  _one_line(err, str(p), needle)


@pytest.mark.parametrize("raw,needle", [
    (b"\x89PNG\r\n\x1a\n\x00\x00binary", "not UTF-8"), (b"[{", "invalid JSON"),
    (b"", "invalid JSON"), (b'[{"mean_vector": [NaN]}]', "DoF 1"),
    (b"[" * 100000, "invalid JSON"),
], ids=["binary", "truncated", "empty", "nan", "deeply nested"])
def test_lab_promp_unreadable(tmp_path, raw, needle):
  from jaxpick.promp import CorruptProMPError, read_lab_promp
  p = tmp_path / "4.json"
  p.write_bytes(raw)
  with pytest.raises(CorruptProMPError) as e:
    read_lab_promp(p)
  _one_line(e, str(p), needle)


def _folder(tmp_path, files):
  d = tmp_path / "joint_space"
  d.mkdir()
  for name, content in files.items():
    (d / name).write_bytes(content if isinstance(content, bytes)
                           else json.dumps(content).encode())
  return d


def test_lab_folder_skips_each_bad_file_with_one_counted_warning(tmp_path):
  from jaxpick.promp import load_lab_promps
  bad = _promp_entries()
  bad[0]["mean_vector"][0] = "x"
  d = _folder(tmp_path, {"1.json": _promp_entries(), "2.json": b"\xff\xfe\x00",
                         "3.json": [[1, 2], [3]], "4.json": bad})
  with pytest.warns(DatasetWarning) as w:
    s = load_lab_promps(d)
  assert len(w) == 1
  _one_line(w[0].message, str(d), "skipped 3 of 4 ProMP files", "2.json")
  assert [p.name for p in s.sound] == ["1"] and sorted(s.corrupt) == ["2", "3", "4"]


@pytest.mark.parametrize("files,needle", [
    ({"1.json": b"\xff", "2.json": {"a": 1}}, "none of the 2 ProMP files is sound"),
    ({}, "no *.json ProMP files"),
    ({"notes.txt": b"hello"}, "no *.json ProMP files"),
], ids=["only corrupt", "empty", "no json"])
def test_lab_folder_without_a_sound_file(tmp_path, files, needle):
  from jaxpick.promp import load_lab_promps
  d = _folder(tmp_path, files)
  with pytest.raises(DatasetError) as e:
    load_lab_promps(d)
  _one_line(e, str(d), needle)


def test_lab_folder_missing(tmp_path):
  from jaxpick.promp import load_lab_promps
  with pytest.raises(DatasetError) as e:
    load_lab_promps(tmp_path / "nowhere")
  _one_line(e, "nowhere", "not found")


# ----------------------------------------------------------------------------------- Scene

def _scene_kw():
  return dict(file_name="s.png", width=1280, height=720,
              boxes=[[10, 10, 50, 50], [200, 10, 40, 40]], ripe=[True, True],
              occlusion=[0, 3], order=[1, 2])


SCENE_CASES = {
    "width 0": (dict(width=0), "width must be"),
    "width negative": (dict(width=-640), "width must be"),
    "width 1e12": (dict(width=1e12), "width must be"),
    "width nan": (dict(width=math.nan), "width must be"),
    "width fractional": (dict(width=640.5), "width must be"),
    "width a string": (dict(width="640"), "width must be"),
    "height a bool": (dict(height=True), "height must be"),
    "file name empty": (dict(file_name=""), "file_name must be"),
    "boxes (n, 3)": (dict(boxes=[[1, 2, 3], [4, 5, 6]]), "shape (n, 4)"),
    "boxes flat": (dict(boxes=[1, 2, 3, 4, 5, 6, 7, 8]), "shape (n, 4)"),
    "boxes nan": (dict(boxes=[[np.nan, 10, 50, 50], [200, 10, 40, 40]]), "non-finite"),
    "boxes inf": (dict(boxes=[[10, 10, np.inf, 50], [200, 10, 40, 40]]), "non-finite"),
    "boxes strings": (dict(boxes=[["a", "b", "c", "d"]] * 2), "boxes must be an array"),
    "boxes ragged": (dict(boxes=[[1, 2, 3, 4], [1, 2]]), "boxes must be an array"),
    "box zero width": (dict(boxes=[[10, 10, 0, 50], [200, 10, 40, 40]]), "positive width"),
    "box 1e12 px away": (dict(boxes=[[1e12, 10, 5, 5], [200, 10, 40, 40]]), "far outside"),
    "ripe too short": (dict(ripe=[True]), "one value per box"),
    "ripe words": (dict(ripe=["yes", "no"]), "ripe must be"),
    "ripe floats": (dict(ripe=[0.5, 1.0]), "ripe must be booleans"),
    "occlusion code 7": (dict(occlusion=[0, 7]), "occlusion codes"),
    "occlusion fractional": (dict(occlusion=[0.5, 1]), "occlusion must be integers"),
    "order negative": (dict(order=[-1, 2]), "order labels must be >= 0"),
    "order too long": (dict(order=[1, 2, 3]), "one value per box"),
    "ann_ids wrong length": (dict(ann_ids=[1]), "one value per box"),
}


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_scene(case):
  change, needle = SCENE_CASES[case]
  with pytest.raises(DatasetError) as e:
    Scene(**{**_scene_kw(), **change})
  _one_line(e, needle)


def test_a_valid_scene_and_an_empty_one_construct():
  s = Scene(**_scene_kw())
  assert s.n == 2 and s.boxes.dtype == np.float64
  e = Scene(**{**_scene_kw(), "boxes": np.zeros((0, 4)), "ripe": [], "occlusion": [],
               "order": []})
  assert e.n == 0


# --------------------------------------------------------------------------------- configs

SET_CASES = {
    "hidden=0": "must be an integer in [1, 4096]",
    "heads=0": "must be an integer in [1, 64]",
    "num_layers=1": "must be an integer in [2, 32]",
    "features=[]": "non-empty list",
    'features="box"': "non-empty list",
    'features=["box","box"]': "listed twice",
    'features=["box","colour"]': "unknown names ['colour']",
    "holdout_fraction=0": "must be a number in (0, 1)",
    "holdout_fraction=1": "must be a number in (0, 1)",
    "epochs=abc": "must be an integer",
    "epochs=2.5": "must be an integer",
    "epochs=0": "must be an integer in [1,",
    "epochs=true": "must be an integer",
    "epochs=NaN": "must be an integer",
    "learning_rate=fast": "must be a number",
    "learning_rate=-1": "must be a number in (0, 10]",
    "learning_rate=0": "must be a number in (0, 10]",
    "learning_rate=Infinity": "must be a number",
    "dropout=1.5": "must be a number in [0, 1)",
    "dropout=-0.1": "must be a number in [0, 1)",
    "attention_dropout=1": "must be a number in [0, 1)",
    "batch_size=0": "must be an integer in [1,",
    "budget_slack=0.5": "must be a number in [1, 100]",
    "weight_decay=-1": "must be a number in [0, 10]",
    "seed=-3": "must be an integer in [0,",
    "head=lisstwise": "did you mean 'listwise'",
    "optimizer=sgd": "must be one of 'adam', 'adamw'",
    "topology=star": "must be one of",
    "residual=yes": "must be true or false",
    "progress=1": "must be true or false",
    "train_instances=3": "must be a file name",
    "n_shuffles=0": "must be an integer in [1,",
    "patience=-1": "must be an integer in [1,",
    "k=0": "must be an integer in [1, 64]",
}


@pytest.mark.parametrize("override", sorted(SET_CASES))
def test_set_override(override):
  from jaxpick.train import ConfigError, load_config
  with pytest.raises(ConfigError) as e:
    load_config("tiny.json", [override])
  key, value = override.split("=", 1)
  _one_line(e, "--set", f"{key}=", SET_CASES[override])


@pytest.mark.parametrize("override,needle", [
    ("hiden=3", "unknown config key 'hiden' (did you mean 'hidden'?)"),
    ("hidden", "expected KEY=VALUE"), ("=3", "unknown config key ''"),
])
def test_set_malformed(override, needle):
  from jaxpick.train import ConfigError, load_config
  with pytest.raises(ConfigError) as e:
    load_config("tiny.json", [override])
  _one_line(e, "--set", needle)


FILE_CASES = {
    "not json": ("{hidden: 3", "cannot read config"),
    "a list": ("[1, 2]", "holds one JSON object"),
    "unknown key": ('{"hiden": 3}', "unknown config key 'hiden'"),
    "hidden 0": ('{"hidden": 0}', "hidden=0: must be an integer"),
    "epochs a string": ('{"epochs": "10"}', 'epochs="10": must be an integer'),
    "dropout 2": ('{"dropout": 2}', "dropout=2: must be a number in [0, 1)"),
    "binary": ("\udcff\udcfe", "cannot read config"),
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_config_file(tmp_path, case):
  from jaxpick.train import ConfigError, load_config
  text, needle = FILE_CASES[case]
  p = tmp_path / "c.json"
  p.write_bytes(text.encode("utf-8", "surrogateescape"))
  with pytest.raises(ConfigError) as e:
    load_config(p)
  _one_line(e, str(p), needle)


def test_config_file_missing_and_blame():
  from jaxpick.train import ConfigError, load_config
  with pytest.raises(ConfigError) as e:
    load_config("no_such.json")
  _one_line(e, "no_such.json", "config file not found", "tiny.json")
  # a bad --set value is blamed on --set, not on the file
  with pytest.raises(ConfigError) as e:
    load_config("tiny.json", ["hidden=0"])
  assert "tiny.json" not in str(e.value)


def test_config_table_covers_every_field_and_defaults_are_the_shipped_default():
  """Every shipped config loading through its reader: tests/test_config.py."""
  import dataclasses

  from jaxpick.train import CONFIG_DIR, FIELDS, TrainConfig, load_config
  assert set(FIELDS) == {f.name for f in dataclasses.fields(TrainConfig)}
  TrainConfig()   # the dataclass defaults pass their own checks
  assert load_config() == load_config(CONFIG_DIR / "default.json")


def test_holdout_that_leaves_no_scene(tmp_path):
  from jaxpick.train import ConfigError, load_config, train_and_evaluate
  scenes = [Scene(**{**_scene_kw(), "file_name": f"s{i}"}) for i in range(3)]
  with pytest.raises(ConfigError) as e:
    train_and_evaluate(load_config("tiny.json", ["holdout_fraction=0.1"]), tmp_path,
                       train_scenes=scenes, val_scenes=[])
  _one_line(e, "holdout_fraction=0.1", "hold out")


# ----------------------------------------------------------------------------- checkpoints

def _train_scenes(n):
  """``n`` scenes (seed 0) of three ripe 40 px boxes each, picked left to right: the training
  set of the checkpoint fixtures here and in tests/test_bad_inputs_entry_points.py."""
  rng = np.random.default_rng(0)
  scenes = []
  for i in range(n):
    k = 3
    xy = rng.uniform(0, 1000, (k, 2))
    scenes.append(Scene(file_name=f"s{i}", width=1280, height=720,
                        boxes=np.c_[xy, np.full((k, 2), 40.0)], ripe=np.ones(k, bool),
                        occlusion=np.full(k, 3), order=np.argsort(np.argsort(xy[:, 0])) + 1))
  return scenes


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
  from jaxpick.train import load_config, train_and_evaluate
  scenes = _train_scenes(16)
  wd = tmp_path_factory.mktemp("ckpt") / "run"
  cfg = load_config("tiny.json", ["epochs=1", "plots=false", "baselines=false"])
  train_and_evaluate(cfg, wd, train_scenes=scenes, val_scenes=scenes[:4])
  return wd, cfg, scenes


def _copy(wd, tmp_path):
  import shutil
  out = tmp_path / "copy"
  shutil.copytree(wd, out)
  return out


def test_checkpoint_path_that_does_not_exist(trained):
  from jaxpick.train import CheckpointError, restore_params
  wd, _, _ = trained
  with pytest.raises(CheckpointError) as e:
    restore_params(wd / "does_not_exist")
  _one_line(e, "does_not_exist", "no such checkpoint")


def test_checkpoint_folder_that_is_no_work_dir(tmp_path):
  from jaxpick.train import CheckpointError, restore_params
  with pytest.raises(CheckpointError) as e:
    restore_params(tmp_path)
  _one_line(e, str(tmp_path), "not a jaxpick training work dir")


@pytest.mark.parametrize("text,needle", [
    ("{broken", "cannot read config"), ("[1]", "holds one JSON object"),
    ('{"hidden": 0}', "hidden=0: must be an integer"),
], ids=["broken", "a list", "bad value"])
def test_checkpoint_config(trained, tmp_path, text, needle):
  from jaxpick.train import CheckpointError, restore_params
  wd = _copy(trained[0], tmp_path)
  (wd / "checkpoints" / "config.json").write_text(text)
  (wd / "config.json").unlink()
  with pytest.raises(CheckpointError) as e:
    restore_params(wd)
  _one_line(e, "config.json", needle)


def test_truncated_checkpoint_file_is_one_line(trained, tmp_path):
  from jaxpick.train import CheckpointError, restore_params
  wd = _copy(trained[0], tmp_path)
  files = [p for p in (wd / "checkpoints" / "best").rglob("*")
           if p.is_file() and "state" in p.parts and p.stat().st_size > 16]
  assert files
  for p in files:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
  with pytest.raises(CheckpointError) as e:
    restore_params(wd)
  _one_line(e, str(wd / "checkpoints" / "best"), "cannot restore the checkpoint")


def test_deleted_latest_step_resumes_from_best_and_says_so(trained, tmp_path, caplog):
  import logging
  import shutil

  from jaxpick.train import train_and_evaluate
  wd0, cfg, scenes = trained
  wd = _copy(wd0, tmp_path)
  for step in (wd / "checkpoints" / "latest").iterdir():
    if step.name.isdigit():
      shutil.rmtree(step)
  with caplog.at_level(logging.INFO, logger="jaxpick"):
    rep = train_and_evaluate(cfg, wd, train_scenes=scenes, val_scenes=scenes[:4])
  assert "latest checkpoint is missing; resuming after epoch 1 from the best" in caplog.text
  assert rep["epochs_run"] == 1
  assert (wd / "metrics.jsonl").read_text() == (wd0 / "metrics.jsonl").read_text()


def test_resume_with_another_config_names_the_difference(trained):
  from jaxpick.train import CheckpointError, train_and_evaluate
  wd, cfg, scenes = trained
  with pytest.raises(CheckpointError) as e:
    train_and_evaluate(cfg.replace(hidden=5), wd, train_scenes=scenes, val_scenes=[])
  _one_line(e, "different config", "hidden: saved 4 vs now 5")


# ------------------------------------------------------------------------ simulation inputs

def _traj(n=2, t=5):
  from jaxpick.sim import HOME_Q
  return np.tile(np.asarray(HOME_Q, np.float32), (n, t, 1)), np.zeros((n, 3), np.float32)


SIM_CASES = {
    "empty batch": (lambda q, g: (q[:0], g[:0]), "empty batch"),
    "nan angle": (lambda q, g: (np.where(np.arange(7) == 2, np.nan, q), g), "not finite"),
    "inf target": (lambda q, g: (q, g + np.inf), "targets[0] is not finite"),
    "string angles": (lambda q, g: (q.astype(str), g), "must be numbers"),
    "ragged": (lambda q, g: ([[[0.0] * 7] * 3, [[0.0] * 7] * 2], g), "array of numbers"),
    "six joints": (lambda q, g: (q[..., :6], g), "(N, T >= 2, 7)"),
    "one step": (lambda q, g: (q[:, :1], g), "(N, T >= 2, 7)"),
    "targets mismatch": (lambda q, g: (q, g[:1]), "targets must be (N, 3)"),
}


@pytest.mark.parametrize("case", sorted(SIM_CASES))
def test_validate_inputs(case):
  from jaxpick.sim._validate import _check_inputs
  q, g = SIM_CASES[case][0](*_traj())
  with pytest.raises(ValueError) as e:
    _check_inputs(q, g)   # what validate and kinematic_check run first
  _one_line(e, "jaxpick.sim.validate", SIM_CASES[case][1])


FK_CASES = {
    "nan": (np.full((2, 7), np.nan), "not finite in row 0"),
    "inf in row 1": (np.r_[np.zeros((1, 7)), np.full((1, 7), np.inf)], "not finite in row 1"),
    "strings": (np.array([["0.1"] * 7]), "must be numbers"),
    "six joints": (np.zeros((2, 6)), "last axis of 7"),
    "empty": (np.zeros((0, 7)), "no joint angles"),
    "ragged": ([[0.0] * 7, [0.0] * 3], "array of numbers"),
}


@pytest.mark.parametrize("case", sorted(FK_CASES))
def test_forward_kinematics_inputs(case):
  from jaxpick.sim._kinematics import _concrete_joint_angles
  q, needle = FK_CASES[case]
  with pytest.raises(ValueError) as e:
    _concrete_joint_angles(q)   # what forward_kinematics / ee_pose run first
  _one_line(e, needle)


# ------------------------------------------------------------------ command-line arguments

def _cli(capsys, module, argv):
  import importlib
  mod = importlib.import_module(f"jaxpick.cli.{module}")
  try:
    rc = mod.main(argv)
  except SystemExit as e:   # argparse usage errors
    rc = e.code
  err = capsys.readouterr().err.strip().splitlines()
  return rc, err


CLI_CASES = [
    ("train", ["--ensemble", "0"], 2, "--ensemble: must be >= 1"),
    ("train", ["--ensemble", "two"], 2, "expected an integer"),
    ("train", ["--sweep", "5"], 2, "expected A-B"),
    ("train", ["--sweep", "5-2"], 2, "0 <= A <= B"),
    ("train", ["--set", "hidden=0"], 1, "--set: hidden=0: must be an integer"),
    ("train", ["--set", "hiden=3"], 1, "unknown config key 'hiden'"),
    ("train", ["--set", "learning_rate=fast"], 1, 'learning_rate="fast"'),
    ("train", ["--config", "nope.json"], 1, "config file not found"),
    ("train", ["--bogus"], 2, "unrecognized arguments: --bogus"),
    ("evaluate", ["--data", "x.json", "--out", "o"], 2, "--checkpoint"),
    ("evaluate", ["--checkpoint", ".", "--data", "missing.json", "--out", "o"], 1,
     "missing.json: COCO instances file not found"),
    ("evaluate", ["--checkpoint", "RUN/does_not_exist", "--data", "d.json", "--out", "o"], 1,
     "RUN/does_not_exist: no such checkpoint"),
    ("evaluate", ["--checkpoint", "c", "--data", "d", "--out", "o", "--format", "xml"], 2,
     "invalid choice: 'xml'"),
    ("evaluate", ["--checkpoint", ".", "--data", "d", "--out", "o", "--format", "via",
                  "--unripe", "u"], 1, "--unripe applies to COCO data only"),
    ("promp", ["--samples", "0"], 2, "--samples: must be >= 1"),
    ("promp", ["--seed", "-1"], 2, "--seed: must be >= 0"),
    ("promp", ["--data", "no/such/folder"], 2, "is not a folder"),
    ("promp", ["--demos", "no_such.npz"], 2, "is not a file"),
    ("harvest", ["--samples", "0"], 2, "--samples: must be >= 1"),
    ("harvest", ["--pixel-noise", "-2"], 2, "must be >= 0.0"),
    ("harvest", ["--pixel-noise", "nan"], 2, "finite"),
    ("harvest", ["--modes", "pick_some"], 2, "invalid choice"),
    ("harvest", ["--schedulers", "fastest"], 2, "unknown name 'fastest'"),
    ("harvest", ["--gat", "no/such/run"], 2, "is not a folder"),
    ("harvest", ["--clusters", "-1"], 2, "must be >= 0"),
    ("harvest", ["--clusters", "0", "9"], 2, "--clusters: [9] out of range"),
    ("heuristics", ["--shuffles", "0"], 2, "--shuffles: must be >= 1"),
    ("heuristics", ["--unripe", "u.json"], 2, "--unripe needs --data"),
    ("heuristics", ["--data", "missing.json"], 1, "missing.json: COCO instances file"),
    ("dataset", [], 2, "required: --out"),
    ("dataset", ["--out", "o", "--scenes", "0"], 2, "--scenes: must be >= 1"),
    ("dataset", ["--out", "o", "--val-fraction", "1.5"], 2, "must be in [0, 1)"),
    ("demos", ["--t-min", "300", "--t-max", "150"], 2, "--t-min <= --t-max"),
    ("demos", ["--per-target", "0"], 2, "must be >= 1"),
    ("validate", [], 2, "one of the arguments --real --demos is required"),
    ("validate", ["--demos", "d.npz", "--durations", "-1"], 2, "must be > 0.0"),
    ("validate", ["--demos", "d.npz", "--backend", "gpu"], 2, "invalid choice"),
    ("deep_promp", ["--mlp-steps", "-1"], 2, "--mlp-steps: must be >= 0"),
    ("deep_promp", ["--data", "no_such.npz"], 1, "no_such.npz: no such image demonstration"),
    ("deep_promp", ["--set", "rnk=3"], 1, "unknown config key 'rnk'"),
    ("train_deep_promp", ["--set", "geometry=xyz"], 1, "geometry=\"xyz\""),
    ("train_deep_promp", ["--config", "nope.json"], 1, "config file not found"),
    ("deep_promp_data", ["--views", "0"], 2, "--views: must be >= 1"),
    ("deep_promp_data", ["--demos", "no_such.npz"], 1, "no_such.npz: no such file"),
    ("demo", ["--skip", "everything"], 2, "unknown step(s) ['everything']"),
    ("demo", ["--gat-models", "0"], 2, "must be >= 1"),
]


@pytest.mark.parametrize("module,argv,rc,needle", CLI_CASES,
                         ids=[f"{m} {' '.join(a)}" for m, a, _, _ in CLI_CASES])
def test_cli_arguments(tmp_path, monkeypatch, capsys, module, argv, rc, needle):
  monkeypatch.chdir(tmp_path)
  got, err = _cli(capsys, module, argv)
  assert got == rc, err
  assert len(err) == 1, err
  assert err[0].startswith("jaxpick-") and "error:" in err[0] and needle in err[0], err


def test_cli_debug_shows_the_traceback(tmp_path, monkeypatch, capsys):
  from jaxpick.train import ConfigError
  monkeypatch.chdir(tmp_path)
  with pytest.raises(ConfigError):
    _cli(capsys, "train", ["--set", "hidden=0", "--debug"])


def test_mistyped_jaxpick_data_is_an_error_naming_it(monkeypatch, tmp_path):
  from jaxpick._paths import DataEnvError, data_root
  monkeypatch.setenv("JAXPICK_DATA", str(tmp_path / "dta"))
  for required in (True, False):
    with pytest.raises(DataEnvError) as e:
      data_root(required=required)
    _one_line(e, "$JAXPICK_DATA=", "dta", "no such folder")
  # and a command that falls back to synthetic scenes when the data is absent does not
  # fall back: it stops with that one line
  import io
  from contextlib import redirect_stderr

  from jaxpick.cli.heuristics import main
  err = io.StringIO()
  with redirect_stderr(err):
    assert main(["--out", str(tmp_path / "o"), "--shuffles", "1"]) == 1
  assert err.getvalue().strip().startswith("jaxpick-heuristics: error: $JAXPICK_DATA=")


def test_every_option_has_help_and_shows_its_default():
  import argparse
  import importlib

  from jaxpick.cli import COMMANDS
  for prog, module in COMMANDS.items():
    ap = importlib.import_module(f"jaxpick.cli.{module}").parser()
    assert ap.prog == prog
    text = ap.format_help()
    for a in ap._actions:
      if isinstance(a, argparse._HelpAction):
        continue
      assert a.help, (prog, a.option_strings)
      if a.default not in (None, False, [], argparse.SUPPRESS) and a.nargs != 0:
        assert "default" in ap._get_formatter()._get_help_string(a), (prog, a.option_strings)
    assert "--debug" in text


def test_console_commands_match_the_package():
  import tomllib

  from jaxpick.cli import COMMANDS
  scripts = tomllib.loads((pathlib.Path(__file__).parents[1] / "pyproject.toml").read_text()
                          )["project"]["scripts"]
  assert {k: v.split(":")[0].rsplit(".", 1)[1] for k, v in scripts.items()
          if k in COMMANDS} == COMMANDS


def test_forward_kinematics_refuses_booleans():
  from jaxpick.sim._kinematics import _concrete_joint_angles
  with pytest.raises(ValueError) as e:
    _concrete_joint_angles(np.ones((1, 7), bool))
  _one_line(e, "must be numbers")


@pytest.mark.parametrize("content,needle", [
    (None, "no such demonstration file"), (b"garbage", "not a readable .npz"),
    ({"q": np.zeros((2, 5, 7), np.float32)}, "missing keys"),
], ids=["missing", "garbage", "missing keys"])
def test_demonstration_file(tmp_path, content, needle):
  from jaxpick.sim import load_demos
  p = tmp_path / "demos.npz"
  if isinstance(content, bytes):
    p.write_bytes(content)
  elif content is not None:
    np.savez(p, **content)
  with pytest.raises(DatasetError) as e:
    load_demos(p)
  _one_line(e, str(p), needle)


def test_resumable_json_lines_drop_a_torn_tail_and_refuse_a_corrupt_middle(tmp_path):
  """The writer/reader pair every resumable job uses (outcome labels, benchmark plants): a
  torn last line is dropped and cut off the file, so the next append starts a line of its
  own; a bad line elsewhere is an error naming the file and the line."""
  from jaxpick.data import DatasetError, append_json_line, done_records, read_json_lines
  path = tmp_path / "runs.jsonl"
  assert done_records(path) == set()
  for p in (3, 5):
    append_json_line(path, {"plant": p, "x": np.float32(0.5), "a": np.arange(2)})
  with open(path, "a") as f:
    f.write('{"plant": 7, "x"')                    # a writer killed mid-line
  assert done_records(path) == {3, 5}
  append_json_line(path, {"plant": 7})
  rows, torn = read_json_lines(path)
  assert not torn and [r["plant"] for _, _, r in rows] == [3, 5, 7]
  assert rows[0][2]["a"] == [0, 1] and rows[0][2]["x"] == 0.5
  path.write_text(path.read_text().replace('{"plant": 5', '{"plant": 5,,', 1))
  with pytest.raises(DatasetError, match=r"runs\.jsonl: line 2"):
    done_records(path)
