from services.recorder.log_files import next_log_path


def test_indices_continue_after_the_highest_existing_file(tmp_path):
    assert next_log_path(tmp_path, "s1").name == "s1.000.mcap"
    (tmp_path / "s1.000.mcap").touch()
    (tmp_path / "s1.003.mcap").touch()
    (tmp_path / "other.007.mcap").touch()
    assert next_log_path(tmp_path, "s1").name == "s1.004.mcap"
