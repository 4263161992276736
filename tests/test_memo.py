"""vsr_mj/system/memo.py: values made once a key, the least recently used dropped first."""

from vsr_mj.system.memo import Memo


def test_a_memo_makes_each_value_once_and_drops_the_least_recently_used():
    made = []
    memo = Memo(2)

    def get(key):
        return memo.get(key, lambda: made.append(key) or key.upper())

    assert [get("a"), get("b"), get("a")] == ["A", "B", "A"] and made == ["a", "b"]
    get("c")  # full: "b", used least recently, goes
    assert [get("a"), get("c")] == ["A", "C"] and made == ["a", "b", "c"]
    assert get("b") == "B" and made == ["a", "b", "c", "b"]
    memo.clear()
    get("a")
    assert made[-1] == "a"
