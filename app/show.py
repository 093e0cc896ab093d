"""`teachcell show DIR`: a recorded episode (see app/episode.py) as one static HTML page."""

from __future__ import annotations

import html
import json
from pathlib import Path

from domains import atomic


def show(folder: str | Path) -> Path:
    """One static HTML page (no server, no network) of a recorded episode: `folder/index.html`.

    A script at the end marks on the page, and on `<body data-images=... data-broken=...>`, how many
    images loaded, so a person sees a warning and a headless browser test can read the count."""
    folder = Path(folder)
    index = folder / "episode.json"
    if not index.exists():
        raise FileNotFoundError(f"{folder}: no episode.json; record one with `teachcell solve --record {folder}`")
    files = json.loads(index.read_text())
    report = json.loads((folder / files["report"]).read_text())
    e = html.escape
    ok = report["success"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>teachcell episode</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:1400px}img{max-width:100%;border:1px solid #ccc}"
        "figure{margin:1em 0}.ok{color:#080}.bad{color:#b00}td,th{padding:2px 8px;text-align:left}"
        "#broken{display:none;background:#fdd;padding:1em}</style></head><body>",
        "<div id='broken'></div>",
        f"<h1>Episode: <span class='{'ok' if ok else 'bad'}'>{e(report['status'])}</span></h1>",
        f"<p>Goals: {e(', '.join(report['goals']))}<br>Perception: {e(report['perception'])}; planner: "
        f"{e(report['planner'])}; {report['replans']} re-plan(s); {report['sim_seconds']:.1f} s simulated, "
        f"{report['wall_seconds']:.1f} s wall.</p>",
        "<p>Goals in simulator truth: "
        + ", ".join(f"{e(g)} = {'yes' if v else 'NO'}" for g, v in report["goals_in_truth"].items())
        + "</p>",
    ]
    if "video" in files:
        parts.append(f"<h2>Episode</h2><figure><img src='{e(files['video'])}' alt='episode'></figure>")
    if "plans" in files:
        parts.append(f"<h2>Plans</h2><figure><img src='{e(files['plans'])}' alt='plans'></figure>")
    for i, p in enumerate(report["plans"], start=1):
        parts.append(f"<p>plan {i}: {e(' -> '.join(p) or '(empty: the goal already holds)')}</p>")
    for t in files["trees"]:
        parts.append(f"<h2>Behaviour tree ({e(t)})</h2><figure><img src='{e(t)}' alt='{e(t)}'></figure>")
    parts.append("<h2>Perceptions</h2>")
    for p in files["perceptions"]:
        parts.append(
            f"<figure><img src='{e(p['image'])}' alt='{e(p['image'])}'><figcaption>t = {p['time']:.1f} s: "
            f"{len(p['detections'])} detections</figcaption></figure>"
        )
    parts.append("<h2>Log</h2><table><tr><th>status</th><th>node</th><th>detail</th></tr>")
    for entry in report["log"]:
        parts.append(f"<tr><td>{e(entry['status'])}</td><td>{e(entry['node'])}</td><td>{e(entry['detail'])}</td></tr>")
    parts.append("</table>")
    parts.append(
        f"<p>Robot commands: <a href='{e(files['robot'])}'>{e(files['robot'])}</a> (format: docs/record_format.md)</p>"
    )
    parts.append(
        "<script>window.addEventListener('load',function(){var all=Array.from(document.images);"
        "var bad=all.filter(function(i){return !(i.complete&&i.naturalWidth>0)});"
        "document.body.dataset.images=all.length;document.body.dataset.broken=bad.length;"
        "if(bad.length){var b=document.getElementById('broken');b.style.display='block';"
        "b.textContent=bad.length+' image(s) did not load: '+bad.map(function(i){return i.alt}).join(', ');}});"
        "</script></body></html>"
    )
    out = folder / "index.html"
    atomic.write_text(out, "\n".join(parts) + "\n")
    return out
