"""``index.html`` from ``summary.json``: one static page, relative links only, so it opens from disk."""
from __future__ import annotations

import html
from typing import Any

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:14px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}
th{background:#f2f2f2}figure{margin:1.5em 0}img{max-width:100%}figcaption{font-size:13px;color:#555}
.note{background:#fff6d6;padding:.5em 1em;border-left:4px solid #e0b000}code{background:#f4f4f4;padding:0 3px}"""


def _e(v: Any) -> str:
    return html.escape("-" if v is None else str(v))


def _table(rows: list[dict], cols: list[tuple[str, str]]) -> str:
    head = "".join(f"<th>{_e(title)}</th>" for _, title in cols)
    body = "".join("<tr>" + "".join(f"<td>{_e(r.get(key))}</td>" for key, _ in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def page(summary: dict[str, Any]) -> str:
    """The whole page; every number comes from ``summary`` as printed by ``str``."""
    s = summary
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{_e(s['title'])}</title>"
             f"<style>{STYLE}</style></head><body>",
             f"<h1>{_e(s['title'])}</h1>",
             f"<p>Mode <b>{_e(s['mode'])}</b>; ended: {_e(s['reason'])}; session {_e(s['recording']['duration_s'])} s, "
             f"{_e(s['recording']['messages'])} messages recorded in <a href='{_e(s['recording']['file'])}'>"
             f"{_e(s['recording']['file'])}</a> (opens in Foxglove; <code>hubot replay</code> plays it back). "
             f"Gestures shown: {_e(', '.join(s['gestures']))}. Nodes known before this run: "
             f"{_e(' '.join(map(str, s['known_before'])) or 'none')}.</p>"]
    for note in s.get("notes", []):
        parts.append(f"<p class='note'>{_e(note)}</p>")
    parts.append("<h2>Figures</h2>")
    for f in s["figures"]:
        parts.append(f"<figure id='{_e(f['id'])}'><img src='{_e(f['file'])}' alt='{_e(f['caption'])}'>"
                     f"<figcaption>{_e(f['caption'])}</figcaption></figure>")
    v = s.get("video") or {}
    if v.get("file"):
        parts.append(f"<h2>Video</h2><video controls width='640' src='{_e(v['file'])}'></video>"
                     f"<p>{_e(v['seconds'])} s: the head camera with the detected hand (left) and the robot seen "
                     f"from outside (right). <a href='{_e(v['file'])}'>{_e(v['file'])}</a></p>")
    parts.append("<h2>Recognition</h2><p>Which SOM node each gesture (named by the sim's truth) went to.</p>")
    parts.append(_table(s["recognition"], [("gesture", "gesture (sim's truth)"), ("learned_nodes", "learned as node(s)"),
                                           ("new_nodes", "new nodes"), ("known_nodes", "known nodes"),
                                           ("known_from_earlier_run", "known from an earlier run"),
                                           ("answered_nodes", "answered with node(s)"), ("unknown", "not recognised")]))
    parts.append("<h2>Trials and timings</h2>")
    parts.append(_table(s["trials"], [("episode", "#"), ("gesture", "gesture"), ("result", "result"), ("node", "node"),
                                      ("status", "new/known"), ("fitness", "fitness"), ("mean_error_mm", "mean error mm"),
                                      ("evaluations", "evaluations"), ("plan_ms", "trial ms"),
                                      ("ssga2_ms", "SSGA-2 runs ms"), ("scale", "planned size"),
                                      ("size_cm", "hand cm"), ("lateness", "behind the person"),
                                      ("gave_up", "gave up"), ("moved_cm", "moved within reach cm"),
                                      ("answer", "answer"),
                                      ("duration_s", "gesture s"), ("to_result_s", "gesture end -> result s"),
                                      ("to_played_s", "gesture end -> played s")]))
    parts.append(_table([{"k": k, "v": v} for k, v in s["timings"].items()], [("k", "timing"), ("v", "value")]))
    if s.get("fidelity"):
        parts.append("<h2>Imitation fidelity</h2>")
        parts.append(_table(s["fidelity"], [("gesture", "gesture"), ("disparity", "disparity"),
                                            ("timing_error", "timing error"), ("direction_kept", "direction kept"),
                                            ("extent_cm", "robot hand cm")]))
    if s.get("behaviour_changes"):
        parts.append("<h2>Behaviour</h2><details><summary>Every switch the motion process made, with its reason "
                     f"({len(s['behaviour_changes'])})</summary>")
        parts.append(_table(s["behaviour_changes"], [("t_s", "t (s)"), ("behaviour", "behaviour"),
                                                     ("reason", "reason")]) + "</details>")
    parts.append(f"<p><small>Generated {_e(s['generated'])}; the numbers are in "
                 f"<a href='summary.json'>summary.json</a>.</small></p></body></html>")
    return "\n".join(parts)
