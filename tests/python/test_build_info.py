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
