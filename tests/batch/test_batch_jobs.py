"""Reading the jobs of a batch (CSV, YAML, JSON, cross product) and the manifest's rules."""

from __future__ import annotations

import json

import pytest

from charanim.batch.jobs import Job, cross_product, jobs_from_records, read_jobs
from charanim.batch.state import FORMAT, Manifest, atomic_write_text, file_hash
from charanim.errors import InputError

RECORDS = [
    {"picture": "ad_char1", "motion": "jump_fair", "output": "a.mp4", "size": "160x120"},
    {"picture": "ad_char2", "motion": "dab_fair", "output": "b/c.gif", "in_place": True},
]


def test_csv_yaml_and_json_give_the_same_jobs(tmp_path):
    (tmp_path / "jobs.csv").write_text(
        "picture,motion,output,size,in_place\n"
        "ad_char1,jump_fair,a.mp4,160x120,\n"
        "\n"
        "ad_char2,dab_fair,b/c.gif,,yes\n"
    )
    (tmp_path / "jobs.json").write_text(json.dumps(RECORDS))
    (tmp_path / "jobs.yaml").write_text(
        "jobs:\n"
        "  - {picture: ad_char1, motion: jump_fair, output: a.mp4, size: 160x120}\n"
        "  - {picture: ad_char2, motion: dab_fair, output: b/c.gif, in_place: true}\n"
    )
    expected = [
        Job("ad_char1", "jump_fair", "a.mp4", ("--size", "160x120")),
        Job("ad_char2", "dab_fair", "b/c.gif", ("--in-place",)),
    ]
    for name in ("jobs.csv", "jobs.json", "jobs.yaml"):
        assert read_jobs(tmp_path / name) == expected, name


def test_a_job_means_what_animate_means(tmp_path):
    job = jobs_from_records(
        [
            {
                "picture": "ad_char1",
                "motion": "jump_fair",
                "output": "x.webm",
                "fps": 12,
                "keep_heading": "false",
                "deformer": "arap",
                "blend-in": "0.5",
            }
        ]
    )[0]
    args = job.args(tmp_path / "x.webm")
    assert args.character == "ad_char1" and args.motion == "jump_fair"
    assert args.output == str(tmp_path / "x.webm") and args.quiet
    assert args.fps == 12.0 and args.keep_heading is False and args.deformer == "arap"
    assert args.blend_in == 0.5 and args.in_place is False and args.frames is None


def test_files_named_in_a_jobs_file_are_found_beside_it(tmp_path):
    (tmp_path / "pic.png").write_bytes(b"")
    (tmp_path / "j.json").write_text("{}")
    (tmp_path / "jobs.csv").write_text(
        "picture,motion,output,joints\npic.png,jump_fair,o.gif,j.json\n"
    )
    job = read_jobs(tmp_path / "jobs.csv")[0]
    assert job.picture == str(tmp_path / "pic.png")
    assert job.motion == "jump_fair"  # no such file there: a bundled name
    assert job.option("joints") == str(tmp_path / "j.json")


@pytest.mark.parametrize(
    ("record", "message"),
    [
        ({"picture": "a", "motion": "m"}, r"job 1: no output"),
        ({"picture": "a", "motion": "m", "output": "o.gif", "fsp": 3}, r"unknown column .*'fsp'"),
        (
            {"picture": "a", "motion": "m", "output": "o.gif", "deformer": "foo"},
            r"job o.gif: argument --deformer: invalid choice: 'foo'",
        ),
        ({"picture": "a", "motion": "m", "output": "o.gif", "fps": "x"}, r"--fps: invalid float"),
        (
            {"picture": "a", "motion": "m", "output": "o.gif", "in_place": "maybe"},
            r"in_place must be true or false, got 'maybe'",
        ),
        (
            {"picture": "a", "motion": "m", "output": "o.gif", "export_rig": "r.json"},
            r"'export_rig' cannot be set per job",
        ),
        ({"picture": "a", "motion": "m", "output": "../o.gif"}, r"relative name inside"),
        ({"picture": "a", "motion": "m", "output": "/tmp/o.gif"}, r"relative name inside"),
        ({"picture": "a", "motion": "m", "output": ".batch/o.gif"}, r"the batch's own"),
        ({"picture": "a", "motion": "m", "output": "batch.json"}, r"the batch's own file"),
        ("a,m,o", r"expected a mapping"),
    ],
)
def test_bad_jobs_are_refused_naming_the_problem(record, message):
    with pytest.raises(InputError, match=message):
        jobs_from_records([record])


def test_two_jobs_may_not_share_an_output():
    rec = {"picture": "a", "motion": "m", "output": "o.gif"}
    with pytest.raises(InputError, match=r"job 2: output o.gif is also job 1's"):
        jobs_from_records([rec, {**rec, "motion": "n"}])


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("j.csv", "picture,output\na,b\n", r"header row must name .* \(missing motion\)"),
        ("j.csv", "picture,motion,output\na,m,o.gif,extra\n", r"line 2 has more cells"),
        ("j.csv", "picture,motion,output\n", r"no jobs"),
        ("j.json", "[{", r"not valid JSON"),
        ("j.yaml", "- [a: b", r"not valid YAML"),
        ("j.json", '{"a": 1}', r"expected a list of jobs, got dict"),
        ("j.txt", "x", r"a jobs file is .csv, .yaml, .yml or .json"),
    ],
)
def test_bad_jobs_files_are_refused(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=message):
        read_jobs(tmp_path / name)
    with pytest.raises(InputError, match=r"no such jobs file"):
        read_jobs(tmp_path / "missing.csv")


def test_cross_product_of_a_folder_and_clips(tmp_path):
    (tmp_path / "kid.png").write_bytes(b"")
    (tmp_path / "kid.mask.png").write_bytes(b"")  # a mask, not a picture
    (tmp_path / "notes.txt").write_text("")
    (tmp_path / "empty").mkdir()  # neither kind of character folder
    jobs = cross_product(tmp_path, ["jump_fair", "clips/dab.bvh"], options={"size": "0.5"})
    assert [(j.picture, j.motion, j.output) for j in jobs] == [
        (str(tmp_path / "kid.png"), "jump_fair", "kid_jump_fair.mp4"),
        (str(tmp_path / "kid.png"), "clips/dab.bvh", "kid_dab.mp4"),
    ]
    assert all(j.options == ("--size", "0.5") for j in jobs)
    names = cross_product(["ad_char1", "ad_char2"], ["jump_fair"], suffix="")
    assert [j.output for j in names] == ["ad_char1_jump_fair", "ad_char2_jump_fair"]
    with pytest.raises(InputError, match=r"no pictures"):
        cross_product(tmp_path / "empty", ["jump_fair"])
    with pytest.raises(InputError, match=r"no such folder"):
        cross_product(tmp_path / "nope", ["jump_fair"])
    with pytest.raises(InputError, match=r"same name would share outputs"):
        cross_product(["a/kid.png", "b/kid.png"], ["jump_fair"])


def test_the_manifest_says_which_jobs_are_finished(tmp_path):
    m = Manifest(tmp_path)
    assert m.jobs == {}
    (tmp_path / "a.gif").write_bytes(b"x")
    m.update("a.gif", key="k1", state="done")
    m.update("b.gif", key="k2", state="failed", error="boom")
    m.update("c.gif", key="k3", state="pending")
    m.save()
    again = Manifest(tmp_path)
    assert again.jobs["b.gif"]["error"] == "boom"
    assert again.finished("a.gif", "k1", retry_failed=False) == "done"
    assert again.finished("a.gif", "changed", retry_failed=False) is None
    assert again.finished("b.gif", "k2", retry_failed=False) == "failed"
    assert again.finished("b.gif", "k2", retry_failed=True) is None
    assert again.finished("c.gif", "k3", retry_failed=False) is None  # stopped during it
    (tmp_path / "a.gif").unlink()
    assert again.finished("a.gif", "k1", retry_failed=False) is None  # output gone
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_the_manifest_file_is_json_with_one_job_a_line_and_follows_every_update(tmp_path):
    m = Manifest(tmp_path)
    for k in range(3):
        m.update(f"d/{k}.gif", key=f"k{k}", state="pending", options=["--size", "2"])
    m.save()
    m.update("d/1.gif", state="done", error=None, seconds=1.5)  # changed after a save
    m.update('a "quoted" name.gif', key="q", state="failed", error="line\nbreak")
    m.save()
    text = (tmp_path / "batch.json").read_text()
    doc = json.loads(text)  # the oracle: Python's JSON reader
    assert doc["format"] == FORMAT and doc["jobs"] == m.jobs
    assert list(doc["jobs"]) == sorted(m.jobs)
    assert doc["jobs"]["d/1.gif"]["state"] == "done" and doc["jobs"]["d/1.gif"]["seconds"] == 1.5
    assert len(text.splitlines()) == 2 + len(m.jobs)  # the header, a line per job, the end
    assert Manifest(tmp_path).jobs == m.jobs


@pytest.mark.parametrize("text", ["{", '{"format": "other/1", "jobs": {}}', '{"format": 1}'])
def test_a_foreign_batch_json_is_refused_and_kept(tmp_path, text):
    (tmp_path / "batch.json").write_text(text)
    with pytest.raises(InputError, match=r"not a charanim batch manifest"):
        Manifest(tmp_path)
    assert (tmp_path / "batch.json").read_text() == text


def test_atomic_writes_and_hashes(tmp_path):
    p = tmp_path / "f.txt"
    atomic_write_text(p, "one")
    h1 = file_hash(p)
    atomic_write_text(p, "two")
    assert p.read_text() == "two" and file_hash(p) != h1
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def test_without_ray_the_ray_engine_says_how_to_install_it(tmp_path, monkeypatch):
    import charanim

    jobs = [{"picture": "ad_char1", "motion": "jump_fair", "output": "a.gif"}]
    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # as if not installed
    with pytest.raises(InputError, match=r'pip install "charanim\[ray\]"'):
        charanim.batch(jobs, tmp_path / "out", engine="ray")
    assert not (tmp_path / "out").exists()  # refused before anything was made
    with pytest.raises(InputError, match=r"engine must be one of local, ray"):
        charanim.batch(jobs, tmp_path / "out", engine="dask")
    with pytest.raises(InputError, match=r"ray_outputs must be one of shared, driver"):
        charanim.batch(jobs, tmp_path / "out", engine="ray", ray_outputs="nfs")
