"""`cosim report`: one self-contained HTML file of a run, that opens offline.

Everything is inline: the figures as SVG data URIs (the same figures as `cosim plot`), the
stick-figure coordinates of the animation as JSON (`gait`, one frame per 1/`FPS` s of
simulated time) drawn by a small canvas player, the style sheet and the script. No network.

Sections: status and run health (the sidecar's ``health``: its warnings highlighted, its
other entries listed as they come), the gait animation (time slider, play/pause, speed),
every figure with its caption, metrics tables, the run (versions, algorithm, step, wall
time, coupling), the scenario, every recorded signal (unit, range, final value) and a
generic figure of the signals no other figure shows. Progress (`cosim.progress`) counts the
kinds of figure drawn.

When the page has drawn its first frame and decoded every figure it sets
``<body data-report="ready">`` (``"error"`` and a message in ``#report-status`` if not).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path

import numpy as np
from matplotlib.colors import to_hex

from cosim import figure_style as style
from cosim import progress
from cosim.sweep.metrics import compute as run_metrics

from . import figures, signals
from .animation import colours
from .gait import arrow_scale, frame_rows
from .gait import read as read_gait
from .results import Results, read

FPS = 50.0  # frames per simulated second in the report's player
GENERIC_LIMIT = 48  # signals of the generic figure at most (the table lists them all)

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1100px;padding:0 1.2em 3em;
color:#1b1b1b;line-height:1.4}
h1{margin:.6em 0 .1em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
nav a{margin-right:1em}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
td,th{border:1px solid #ddd;padding:.2em .5em;text-align:left;vertical-align:top}th{background:#f4f4f4}
td.num{text-align:right;font-variant-numeric:tabular-nums}tr.bad td,tr.bad th{background:#fde2e1;color:#8a1410;font-weight:600}
.status{display:inline-block;padding:.2em .7em;border-radius:4px;font-weight:600}
.ok{background:#e3f4e3;color:#14591b}.bad{background:#fde2e1;color:#8a1410}
.health{border:2px solid #7a9;background:#f3faf5;padding:.6em 1em;border-radius:6px}
.health.warn{border-color:#c0241b;background:#fff1f0}.health.none{border-color:#bbb;background:#f6f6f6}
.health .warnings li{color:#8a1410;font-weight:600}
.warning-banner{background:#c0241b;color:#fff;padding:.5em 1em;border-radius:6px;font-weight:600;margin:.6em 0}
figure{margin:1.2em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.88em;color:#333;max-width:60em}
#player canvas{border:1px solid #bbb;background:#fff;max-width:100%}
.controls{display:flex;gap:.8em;align-items:center;margin:.4em 0}.controls input[type=range]{flex:1}
pre{background:#f7f7f7;padding:.6em;overflow:auto;font-size:.85em}
.legend{font-size:.85em;color:#333}.swatch{display:inline-block;width:1.2em;height:.7em;vertical-align:middle}
"""

PLAYER = r"""
(function () {
  const status = document.getElementById("report-status");
  function fail(message) { document.body.dataset.report = "error"; status.textContent = "error: " + message; }
  window.addEventListener("error", function (e) { fail(e.message); });
  const data = JSON.parse(document.getElementById("gait-data").textContent);
  const canvas = document.getElementById("gait-canvas");
  const slider = document.getElementById("gait-slider");
  const play = document.getElementById("gait-play");
  const speed = document.getElementById("gait-speed");
  const clock = document.getElementById("gait-clock");
  const ctx = canvas.getContext("2d");
  const [x0, x1, z0, z1] = data.bounds;
  const s = Math.min(canvas.width / (x1 - x0), canvas.height / (z1 - z0));
  const X = x => (x - x0) * s, Z = z => canvas.height - (z - z0) * s;
  const n = data.time.length;
  slider.max = n - 1;
  function line(points, colour, width, dash) {
    if (points.some(p => p[0] === null || p[1] === null)) return;
    ctx.beginPath(); ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.setLineDash(dash || []);
    points.forEach((p, i) => i ? ctx.lineTo(X(p[0]), Z(p[1])) : ctx.moveTo(X(p[0]), Z(p[1])));
    ctx.stroke(); ctx.setLineDash([]);
  }
  function draw(k) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#d9d9d9"; ctx.fillRect(0, Z(0), canvas.width, canvas.height - Z(0));
    line([[x0, 0], [x1, 0]], "#000", 1.5);
    data.legs.forEach(leg => {
      const p = [];
      for (let i = 0; i < 6; i++) p.push([leg.points[k * 12 + 2 * i], leg.points[k * 12 + 2 * i + 1]]);
      line(p.slice(0, 4), leg.colour, 4); line(p.slice(4), leg.colour, 4);
      ctx.fillStyle = "#222";
      p.slice(1, 4).forEach(q => { ctx.beginPath(); ctx.arc(X(q[0]), Z(q[1]), 3.5, 0, 2 * Math.PI); ctx.fill(); });
    });
    data.muscles.forEach(m => {
      const e = m.ends.slice(k * 4, k * 4 + 4), slack = m.slack[k];
      const c = (slack || m.force[k] === null) ? "#999" : data.palette[Math.min(data.palette.length - 1,
        Math.floor(data.palette.length * Math.max(m.force[k], 0) / data.peak_force))];
      line([[e[0], e[1]], [e[2], e[3]]], c, 3, slack ? [4, 3] : null);
    });
    if (data.push) {
      const fx = data.push[2 * k], fz = data.push[2 * k + 1];
      if ((fx || fz) && fx !== null && fz !== null) {
        const hip = [data.legs[0].points[k * 12 + 2], data.legs[0].points[k * 12 + 3]];
        const tail = [hip[0] - data.arrow_scale * fx, hip[1] - data.arrow_scale * fz];
        line([tail, hip], "#d62728", 3);
        const a = Math.atan2(Z(hip[1]) - Z(tail[1]), X(hip[0]) - X(tail[0]));
        ctx.beginPath(); ctx.fillStyle = "#d62728"; ctx.moveTo(X(hip[0]), Z(hip[1]));
        ctx.lineTo(X(hip[0]) - 12 * Math.cos(a - 0.4), Z(hip[1]) - 12 * Math.sin(a - 0.4));
        ctx.lineTo(X(hip[0]) - 12 * Math.cos(a + 0.4), Z(hip[1]) - 12 * Math.sin(a + 0.4)); ctx.fill();
      }
    }
    clock.textContent = "t = " + data.time[k].toFixed(3) + " s";
    slider.value = k;
  }
  let playing = false, last = null, t = 0;
  function tick(now) {
    if (!playing) return;
    if (last !== null) t += (now - last) / 1000 * parseFloat(speed.value);
    last = now;
    let k = Math.floor(t * data.fps);
    if (k >= n) { k = 0; t = 0; }
    draw(k);
    requestAnimationFrame(tick);
  }
  play.addEventListener("click", () => {
    playing = !playing; play.textContent = playing ? "Pause" : "Play";
    if (playing) { last = null; t = parseInt(slider.value) / data.fps; requestAnimationFrame(tick); }
  });
  slider.addEventListener("input", () => { playing = false; play.textContent = "Play"; draw(parseInt(slider.value)); });
  draw(0);
  const images = Array.from(document.querySelectorAll("figure img"));
  Promise.all(images.map(img => img.decode())).then(() => {
    const broken = images.filter(img => !(img.naturalWidth > 0));
    if (broken.length) { fail(broken.length + " figures did not load"); return; }
    if (document.body.dataset.report === "error") return;
    document.body.dataset.report = "ready";
    status.textContent = "ready: " + images.length + " figures, animation of " + n + " frames";
  }, e => fail("a figure did not decode: " + e));
})();
"""

NO_PLAYER = r"""
(function () {
  const status = document.getElementById("report-status");
  const images = Array.from(document.querySelectorAll("figure img"));
  Promise.all(images.map(img => img.decode())).then(() => {
    document.body.dataset.report = "ready"; status.textContent = "ready: " + images.length + " figures, no animation";
  }, e => { document.body.dataset.report = "error"; status.textContent = "error: " + e; });
})();
"""


def _e(value) -> str:
    return html.escape(str(value))


def _number(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return _e(value)
    if isinstance(value, float) and not math.isfinite(value):
        return "n/a" if math.isnan(value) else _e(value)
    return f"{value:.6g}"


BAD_ROW = " class='bad'"


def _is_record(value) -> bool:
    return isinstance(value, dict) and all(not isinstance(v, (dict, list)) for v in value.values())


def _generic(value) -> str:
    """Any JSON value as HTML: dicts as key/value tables (a dict of flat records as one table,
    a record with ``ok: false`` highlighted), lists as lists."""
    if isinstance(value, dict) and len(value) > 1 and all(_is_record(v) for v in value.values()):
        columns = list(dict.fromkeys(k for record in value.values() for k in record))
        head = "<tr><th></th>" + "".join(f"<th>{_e(c)}</th>" for c in columns) + "</tr>"
        rows = "".join(f"<tr{BAD_ROW if record.get('ok') is False else ''}><th>{_e(key)}</th>"
                       + "".join(f"<td>{_number(record.get(c, ''))}</td>" for c in columns) + "</tr>"
                       for key, record in value.items())
        return f"<table>{head}{rows}</table>"
    if isinstance(value, dict):
        rows = "".join(f"<tr><th>{_e(k)}</th><td>{_generic(v)}</td></tr>" for k, v in value.items())
        return f"<table>{rows}</table>"
    if isinstance(value, list):
        if value and all(not isinstance(v, (dict, list)) for v in value) and len(value) <= 64:
            return _e(", ".join(_number(v) for v in value))
        return "<ul>" + "".join(f"<li>{_generic(v)}</li>" for v in value) + "</ul>"
    return _number(value)


def _warning_text(w) -> str:
    if isinstance(w, dict):
        return "; ".join(f"{k}: {_number(v)}" for k, v in w.items())
    return str(w)


def health_section(r: Results) -> str:
    """The run's health: the sidecar's ``health`` (warnings first, highlighted), and the
    run's status when it did not complete."""
    health = r.sidecar.get("health")
    status = r.sidecar.get("status", "no sidecar")
    parts, warnings = [], []
    if status != "completed":
        warnings.append(f"run status: {status}")
    if r.note and status == "completed":  # the CSV's own end note, when the sidecar does not say it
        warnings.append(r.note)
    if isinstance(health, dict):
        found = health.get("warnings") or []
        warnings += [_warning_text(w) for w in (found if isinstance(found, list) else [found])]
        lines = health.get("summary", health.get("lines"))
        if isinstance(lines, str):
            lines = lines.splitlines()
        if isinstance(lines, list):
            parts.append("<ul class='summary'>" + "".join(f"<li>{_e(_warning_text(x))}</li>" for x in lines) + "</ul>")
        elif lines is not None:
            parts.append(_generic(lines))
        rest = {k: v for k, v in health.items() if k not in ("warnings", "summary", "lines")}
        if rest:
            parts.append(_generic(rest))
    elif isinstance(health, list):
        parts.append("<ul class='summary'>" + "".join(f"<li>{_e(_warning_text(x))}</li>" for x in health) + "</ul>")
    elif health is not None:
        parts.append(f"<p>{_e(health)}</p>")
    else:
        parts.append("<p>The sidecar has no run-health record.</p>")
    head = ""
    if warnings:
        head = (f"<p class='warning-banner' id='health-warnings-banner'>{len(warnings)} warning"
                f"{'s' if len(warnings) > 1 else ''}</p><ul class='warnings'>"
                + "".join(f"<li class='warning'>{_e(w)}</li>" for w in warnings) + "</ul>")
    kind = " warn" if warnings else (" none" if health is None else "")
    return (f"<section id='health' class='health{kind}'><h2>Run health</h2>"
            f"{head}{''.join(parts)}</section>")


def _gait_data(r: Results) -> dict | None:
    rows = frame_rows(r.time, FPS)
    g = read_gait(r, rows)
    if g is None:
        return None
    frame_times = r.time[0] + np.arange(len(rows)) / FPS

    def flat(a: np.ndarray, digits: int = 4) -> list:
        """Rounded values, NaN and inf as null (JSON has no NaN; the player skips them)."""
        return [v if math.isfinite(v) else None for v in np.round(a.astype(float), digits).ravel().tolist()]

    return {
        "fps": FPS,
        "time": flat(frame_times, 4),
        "bounds": list(g.bounds),
        "legs": [{"label": label, "colour": to_hex(style.SERIES[n]), "points": flat(p)} for n, (label, p) in enumerate(g.legs.items())],
        "muscles": [{"name": m.name, "ends": flat(m.ends), "force": flat(m.force, 1), "slack": m.slack.astype(int).tolist()}
                    for m in g.muscles],
        "peak_force": g.peak_force,
        "push": flat(g.push, 2) if g.push is not None else None,
        "arrow_scale": arrow_scale(g),
        "palette": colours(),
    }


def player_section(data: dict | None) -> str:
    if data is None:
        return ("<section id='player'><h2>Gait animation</h2><p>No joint positions recorded "
                "(leg.hip_x/z, leg.knee_x/z, leg.ankle_x/z): nothing to animate.</p></section>")
    x0, x1, z0, z1 = data["bounds"]
    height = 460
    width = int(min(1000, max(420, height * (x1 - x0) / (z1 - z0))))
    palette = data["palette"]
    swatches = "".join(f"<span class='swatch' style='background:{c}'></span>" for c in palette[::4])
    legs = " ".join(f"<span class='swatch' style='background:{leg['colour']}'></span> {_e(leg['label'])}"
                    for leg in data["legs"])
    return (f"<section id='player'><h2>Gait animation</h2>"
            f"<canvas id='gait-canvas' width='{width}' height='{height}'></canvas>"
            "<div class='controls'><button id='gait-play' type='button'>Play</button>"
            "<input id='gait-slider' type='range' min='0' value='0' step='1' aria-label='time'>"
            "<span id='gait-clock'></span><label>speed <select id='gait-speed'>"
            "<option value='0.1'>0.1x</option><option value='0.25' selected>0.25x</option>"
            "<option value='1'>1x</option></select></label></div>"
            f"<p class='legend'>Legs: {legs}. Muscles coloured by force, 0 {swatches} "
            f"{data['peak_force']:.0f} N (the run's peak); grey dashed: slack. Red arrow: push on the hip "
            f"(length at peak force 0.12 m). {len(data['time'])} frames, one per {1e3 / data['fps']:g} ms of "
            "simulated time; schematic trunk, foot and muscle attachments.</p></section>")


SCREEN_SCALE = 1.7  # px on screen per pt of the figure: a 7 in wide figure shows 857 px wide


def _figure_html(d) -> str:
    svg = style.svg_bytes(d.fig)
    uri = "data:image/svg+xml;base64," + base64.b64encode(svg).decode("ascii")
    width = re.search(rb'<svg[^>]*\swidth="([0-9.]+)pt"', svg)
    size = f" width='{float(width.group(1)) * SCREEN_SCALE:.0f}'" if width else ""
    return (f"<figure id='fig-{_e(d.name)}'><img alt='{_e(d.name)}'{size} src='{uri}'>"
            f"<figcaption><b>{_e(d.name)}</b>: {_e(d.caption)}</figcaption></figure>")


def metrics_section(r: Results) -> str:
    s = r.scenario
    push_start = min((p.start for p in s.external_forces), default=float(r.time[0])) if s else float(r.time[0])
    v_max = r.parameter("motor", "V_max")
    values = run_metrics(r.table, push_start, v_max if v_max is not None else float("inf"))
    summary = "".join(f"<tr><th>{_e(k)}</th><td class='num'>{_number(v)}</td></tr>" for k, v in values.items())
    rows = []
    for side in r.sides:
        for m in r.muscles(side):
            tag = f"{side}{m}"
            cells = [tag, *(f"{g:g}" for g in r.gains(m))]
            for column, fn in ((f"muscle_{tag}.f", np.nanmax), (f"drive_{tag}.V", lambda a: np.nanmax(np.abs(a))),
                               (f"drive_{tag}.i", lambda a: np.nanmax(np.abs(a)))):
                cells.append(_number(float(fn(r.table[column].to_numpy()))) if column in r.table else "n/a")
            slack = f"muscle_{tag}.slack"
            if slack in r.table and len(r.time) > 1:
                flags = r.table[slack].to_numpy()[:-1] > 0.5
                cells.append(_number(float(np.sum(np.diff(r.time)[flags]))))
            else:
                cells.append("n/a")
            rows.append("<tr>" + f"<th>{_e(cells[0])}</th>" + "".join(f"<td class='num'>{c}</td>" for c in cells[1:]) + "</tr>")
    muscles = ("<table><tr><th>muscle</th><th>Kp [V/mm]</th><th>Kd [V.s/mm]</th><th>peak force [N]</th>"
               "<th>peak |V| [V]</th><th>peak |i| [A]</th><th>slack time [s]</th></tr>" + "".join(rows) + "</table>"
               if rows else "")
    return (f"<section id='metrics'><h2>Metrics</h2><p>Definitions: <code>cosim.sweep.metrics</code> "
            f"(the same as a sweep's summary).</p><table>{summary}</table>{muscles}</section>")


RUN_KEYS = ("status", "scenario_file", "scenario_sha256", "csv", "algorithm", "extrapolation", "iterations", "step",
            "start_time", "stop_time", "end_time", "wall_time_s", "real_time_factor", "parallel")


def run_section(r: Results) -> str:
    side = r.sidecar
    if not side:
        return "<section id='run'><h2>Run</h2><p>No sidecar (&lt;csv&gt;.json) next to the CSV.</p></section>"
    main = {k: side[k] for k in RUN_KEYS if k in side}
    rest = {k: v for k, v in side.items() if k not in RUN_KEYS + ("scenario", "units", "health")}
    return ("<section id='run'><h2>Run</h2>" + _generic(main)
            + "".join(f"<h3>{_e(k)}</h3>{_generic(v)}" for k, v in rest.items()) + "</section>")


def scenario_section(r: Results) -> str:
    scenario = r.sidecar.get("scenario")
    if scenario is None:
        return ""
    import yaml

    text = yaml.safe_dump(scenario, sort_keys=False, default_flow_style=None)
    return f"<section id='scenario'><h2>Scenario</h2><p>As validated (defaults filled in).</p><pre>{_e(text)}</pre></section>"


def signals_section(r: Results, drawn_columns: set[str]) -> str:
    rows = []
    for c in r.table.columns:
        if c == "time":
            continue
        a = r.table[c].to_numpy()
        rows.append(f"<tr><th>{_e(c)}</th><td>{_e(r.units.get(c, ''))}</td><td class='num'>{_number(float(np.nanmin(a)))}</td>"
                    f"<td class='num'>{_number(float(np.nanmax(a)))}</td><td class='num'>{_number(float(a[-1]))}</td></tr>")
    others = [c for c in r.table.columns if c != "time" and c not in drawn_columns]
    figure = ""
    if others:
        shown = others[:GENERIC_LIMIT]
        with style.applied():
            d = signals.draw(r, shown, "other_signals",
                             f"Recorded signals that no figure above shows ({len(shown)} of {len(others)}"
                             f"{', the first ones' if len(others) > len(shown) else ''}), one panel per unit.")
            figure = _figure_html(d)
    return (f"<section id='signals'><h2>Recorded signals</h2>{figure}<details><summary>{len(rows)} columns: unit, "
            f"min, max, final value</summary><table><tr><th>column</th><th>unit</th><th>min</th><th>max</th>"
            f"<th>final</th></tr>{''.join(rows)}</table></details></section>")


def write(csv: str | Path, output: str | Path | None = None) -> Path:
    """Write the report of the run in `csv` (default: <csv stem>.html next to it)."""
    r = read(csv)
    output = Path(output) if output is not None else r.csv.with_suffix(".html")
    data = _gait_data(r)
    items = []
    with progress.bar(len(figures.FIGURES) + 1, "report", "figure kind") as bar, style.applied():
        for d in figures.draw_all(r, done=bar.update):
            items.append(_figure_html(d))
        others = signals_section(r, set(r.used))
        bar.update()
    sidecar = r.sidecar
    status = sidecar.get("status", "no sidecar")
    description = r.scenario.description if r.scenario else ""
    head = (f"<header><h1>{_e(r.name)}</h1><p>{_e(description)}</p>"
            f"<p><span class='status {'ok' if status == 'completed' else 'bad'}'>{_e(status)}</span> "
            f"{_e(r.csv.name)}: {len(r.table)} rows, t = {r.time[0]:g} .. {r.time[-1]:g} s"
            + (f", {sidecar['wall_time_s']:.2f} s wall" if isinstance(sidecar.get("wall_time_s"), (int, float)) else "")
            + "</p></header><nav><a href='#health'>health</a><a href='#player'>animation</a><a href='#figures'>figures"
            "</a><a href='#metrics'>metrics</a><a href='#run'>run</a><a href='#scenario'>scenario</a>"
            "<a href='#signals'>signals</a></nav>")
    figures_html = (f"<section id='figures'><h2>Figures</h2>{''.join(items)}</section>" if items else
                    "<section id='figures'><h2>Figures</h2><p>No leg figure applies to these columns.</p></section>")
    body = (head + health_section(r) + player_section(data) + figures_html + metrics_section(r) + run_section(r)
            + scenario_section(r) + others + "<p id='report-status'>loading</p>")
    script = ""
    if data is not None:
        payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
        script = f"<script id='gait-data' type='application/json'>{payload}</script><script>{PLAYER}</script>"
    else:
        script = f"<script>{NO_PLAYER}</script>"
    page = (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>cosim report: {_e(r.name)}</title>"
            f"<meta name='generator' content='cosim report'><style>{CSS}</style></head>"
            f"<body data-report='loading'>{body}{script}</body></html>")
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(page, encoding="utf-8")
    return output
