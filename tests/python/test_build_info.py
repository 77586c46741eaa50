import glc_slam


def test_build_info_reports_the_build():
    info = glc_slam.build_info()
    assert info["version"] == glc_slam.__version__
    assert info["ceres_version"].startswith("2.")
    assert info["ceres_suitesparse"] is True
    assert info["eigen_version"].startswith("3.")
    assert isinstance(info["cuda_compiled"], bool)
    if info["cuda_compiled"]:
        assert info["cuda_architectures"]
    assert "cpu" in info["raster_backends"]
    assert ("cuda" in info["raster_backends"]) == info["cuda_compiled"]
    # Built from this checkout (the wheel's side: tests/packaging/test_wheel.sh).
    assert info["installed_as"] == "source" and info["bundled_libraries"] == []
    # has_cuda: the CUDA backend is built and a device is visible, nothing else.
    expected = info["cuda_compiled"] and info["cuda_devices"] > 0
    assert glc_slam.has_cuda() is bool(expected)


def test_demo_writes_images(tmp_path):
    from glc_slam.app.cli import main

    assert (
        main(
            [
                "demo",
                "--out",
                str(tmp_path),
                "--width",
                "64",
                "--height",
                "48",
                "--gaussians",
                "300",
                "--repeats",
                "1",
            ]
        )
        == 0
    )
    for name in ("color.png", "depth.png", "timings.json"):
        assert (tmp_path / name).stat().st_size > 0


def test_demo_refuses_to_overwrite_and_never_writes_through_a_link(tmp_path, capsys):
    from glc_slam.app.cli import main

    small = ["--width", "32", "--height", "24", "--gaussians", "100", "--repeats", "1"]
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), *small]) == 0
    before = (out / "timings.json").read_bytes()
    assert main(["demo", "--out", str(out), *small]) == 1
    assert (
        "holds color.png, depth.png, timings.json already: --overwrite" in capsys.readouterr().err
    )
    assert (out / "timings.json").read_bytes() == before
    victim = tmp_path / "somebody_elses.png"
    victim.write_text("theirs")
    (out / "color.png").unlink()
    (out / "color.png").symlink_to(victim)
    assert main(["demo", "--out", str(out), *small, "--overwrite"]) == 0
    assert victim.read_text() == "theirs" and not (out / "color.png").is_symlink()
