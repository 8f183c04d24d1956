import pytest

from protocols import keys, topics


def test_make_key_and_split_round_trip():
    key = keys.make_key("lab1", "robot", "execute_push/request")
    assert key == "pushlab/lab1/robot/execute_push/request"
    assert keys.split_key(key) == keys.KeyParts("lab1", "robot", "execute_push/request")


@pytest.mark.parametrize("bad", ["Lab", "", "a b", "_x", "a/b", "ä"])
def test_bad_names_are_refused_with_the_name_in_the_message(bad):
    with pytest.raises(keys.KeyNameError, match="lab id"):
        keys.make_key(bad, "robot", "arm_state")


def test_split_key_ignores_foreign_keys():
    assert keys.split_key("other/lab/x/y") is None
    assert keys.split_key("pushlab/lab") is None


def test_per_service_topics_need_a_service_and_subscribe_with_a_wildcard():
    with pytest.raises(ValueError, match="each service"):
        topics.HEARTBEAT.key("lab")
    assert topics.HEARTBEAT.key("lab", "sim") == "pushlab/lab/sim/heartbeat"
    assert topics.HEARTBEAT.pattern("lab") == "pushlab/lab/*/heartbeat"
    assert topics.ARM_STATE.pattern("lab") == "pushlab/lab/robot/arm_state"


def test_every_declared_key_is_found_back_from_its_key():
    for topic in topics.STREAMS:
        key = topic.key("lab", "anyservice") if topic.service == topics.EACH_SERVICE else topic.key("lab")
        assert topics.stream_for_key(key) == topic
    for query in topics.QUERIES:
        assert topics.stream_for_key(query.request_log.key("lab")) == query.request_log
        assert topics.stream_for_key(query.reply_log.key("lab")) == query.reply_log
    assert topics.stream_for_key("pushlab/lab/robot/nothing_here") is None


def test_topic_keys_are_unique():
    all_keys = [t.pattern("lab") for t in topics.STREAMS] + [q.key("lab") for q in topics.QUERIES]
    assert len(all_keys) == len(set(all_keys))
