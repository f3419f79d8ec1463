"""The report's two files: ``index.md`` and the self-contained ``index.html``."""

from __future__ import annotations

import html
import platform
import re
from pathlib import Path

import numpy as np

from .. import __version__

VERDICT_COLOURS = {"reproduced": "#1e8449", "partly": "#b9770e", "not reproduced": "#922b21",
                   "artefact": "#6c3483", "no claim": "#566573"}


def caption(fig) -> str:
    """The command, step, periods, tolerances and run time of a figure's runs."""
    parts = []
    for r in fig.runs:
        ds = r.result
        a = ds.attrs
        bits = [f"`{r.command()}`"]
        if "dt" in ds:
            dt = ds["dt"].values[np.isfinite(ds["dt"].values)]
            spp = ds["steps_per_period"].values if "steps_per_period" in ds else []
            spp = np.asarray(spp)[np.isfinite(np.asarray(spp, dtype=float))] if len(spp) else spp
            if dt.size:
                bits.append(f"step {dt.min():.3g}-{dt.max():.3g} s"
                            + (f" ({int(np.min(spp))}-{int(np.max(spp))} steps per period)"
                               if len(spp) else ""))
        if "transient_periods" in a:
            bits.append(f"{a['transient_periods']} + {a['record_periods']} forcing periods")
        if "period_tol" in a:
            bits.append(f"period tolerance {a['period_tol']:g}, chaos above lambda T = "
                        f"{a['lyap_tol']:g}")
        if a.get("check_step"):
            bits.append("step-checked at dt/2")
        elif "label" in ds:
            bits.append("no step check")
        bits.append(f"{r.seconds:.0f} s{' (cached)' if r.cached else ''}")
        said = [w for w in str(a.get("run_warnings", "")).split("\n") if w]
        if said:
            bits.append("warnings: " + " / ".join(said))
        parts.append("; ".join(bits))
    return " | ".join(parts)


def write(out: Path, mode: str, secs, seconds: float) -> Path:
    md = _markdown(mode, secs, seconds)
    (out / "index.md").write_text(md)
    page = _html(mode, secs, seconds, out)
    (out / "index.html").write_text(page)
    return out / "index.html"


def _findings_rows(secs):
    for s in secs:
        for f in s.findings:
            yield s, f


MODE_NOTES = {
    "quick": "The quick report: few points and short transients (tens of forcing periods), "
             "for a first look and for CI; a label here can change in the full report "
             "(`heavyhaul reproduce --full`, `make reproduce`), which is the one to cite.",
    "full": "The full report, at its default resolution."}


def _head(mode, seconds, secs):
    runs = {r.name: r for s in secs for r in s.ran}
    done = sum(r.seconds for r in runs.values() if not r.cached)
    kept = [r for r in runs.values() if r.cached]
    cache = (f"; {len(kept)} of its {len(runs)} runs loaded from the cache (they took "
             f"{sum(r.seconds for r in kept):.0f} s when computed)") if kept else ""
    return (f"heavyhaul {__version__}, {mode} mode: written in {seconds:.0f} s on "
            f"{platform.machine()} (Python {platform.python_version()}), {done:.0f} s of it "
            f"computing runs{cache}. {MODE_NOTES[mode]} Every "
            "label has passed the step check (its run repeated at half the step) or is "
            "marked not converged, except in the runs whose caption says 'no step check'. "
            "Verdicts are computed from the runs: reproduced, partly (some of the statement, "
            "or only with a documented non-default setting), not reproduced, artefact (the "
            "label appears at some step but does not survive halving it). $E: the envelope "
            "gear with the printed brackets as envelopes, no solid stop, Cc = 2e3 N s/m.")


def _markdown(mode, secs, seconds) -> str:
    lines = ["# The paper, reproduced", "", _head(mode, seconds, secs), "",
             "| section | the paper | found here | verdict |", "|---|---|---|---|"]
    for s, f in _findings_rows(secs):
        lines.append(f"| {s.title.split(':')[0]} | {_cell(f.claim)} | {_cell(f.found)} | "
                     f"**{f.verdict}** |")
    for s in secs:
        lines += ["", f"## {s.title}", "", s.intro, ""]
        for f in s.findings:
            lines += [f"* **{f.verdict}**: {f.claim} Found: {f.found} ({f.evidence})."]
        for t in s.tables:
            lines += ["", t]
        for fig in s.figures:
            lines += ["", f"![{fig.title}](img/{fig.file})", "",
                      f"*{fig.title}.* {fig.caption} {caption(fig)}".strip()]
    return "\n".join(lines) + "\n"


def _cell(text):
    return text.replace("|", "/").replace("\n", " ")


def _md_table_html(t: str) -> str:
    out, rows = [], [ln for ln in t.splitlines()]
    body = []
    for ln in rows:
        if ln.startswith("|"):
            if re.match(r"^\|[-|]+\|$", ln):
                continue
            cells = [c.strip() for c in ln.strip("|").split("|")]
            tag = "th" if not body else "td"
            body.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>")
        elif ln.strip():
            out.append(f"<p>{_inline(ln)}</p>")
    if body:
        out.append("<table>" + "".join(body) + "</table>")
    return "\n".join(out)


def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    return t


def _html(mode, secs, seconds, out: Path) -> str:
    parts = [f"<h1>The paper, reproduced</h1><p class=meta>{_inline(_head(mode, seconds, secs))}</p>",
             "<table class=summary><tr><th>section</th><th>the paper</th><th>found here</th>"
             "<th>verdict</th></tr>"]
    for s, f in _findings_rows(secs):
        c = VERDICT_COLOURS.get(f.verdict, "#000")
        parts.append(f"<tr><td><a href='#{s.key}'>{html.escape(s.title.split(':')[0])}</a></td>"
                     f"<td>{_inline(f.claim)}</td><td>{_inline(f.found)}</td>"
                     f"<td class=verdict style='color:{c}'>{html.escape(f.verdict)}</td></tr>")
    parts.append("</table>")
    scripts = []
    for s in secs:
        parts.append(f"<section id='{s.key}'><h2>{html.escape(s.title)}</h2>"
                     f"<p>{_inline(s.intro)}</p><ul>")
        for f in s.findings:
            c = VERDICT_COLOURS.get(f.verdict, "#000")
            parts.append(f"<li><b style='color:{c}'>{html.escape(f.verdict)}</b>: "
                         f"{_inline(f.claim)} Found: {_inline(f.found)} "
                         f"<i>({_inline(f.evidence)})</i></li>")
        parts.append("</ul>")
        for t in s.tables:
            parts.append(_md_table_html(t))
        for fig in s.figures:
            cap = _inline(f"{fig.caption} {caption(fig)}".strip())
            if fig.explore:
                scripts.append(f"data/{fig.explore}.js")
                parts.append(
                    f"<figure class=explore data-name='{fig.explore}'>"
                    f"<img src='img/{fig.file}' alt='{html.escape(fig.title)}'>"
                    f"<figcaption><b>{html.escape(fig.title)}.</b> Click a point for its views. "
                    f"{cap}</figcaption><div class=views hidden><p class=what></p>"
                    "<canvas class=poincare width=330 height=260></canvas>"
                    "<canvas class=phase width=330 height=260></canvas>"
                    "<canvas class=history width=330 height=260></canvas></div></figure>")
            else:
                parts.append(f"<figure><img src='img/{fig.file}' alt='{html.escape(fig.title)}'>"
                             f"<figcaption><b>{html.escape(fig.title)}.</b> {cap}</figcaption>"
                             "</figure>")
        parts.append("</section>")
    tags = "\n".join(f"<script src='{p}'></script>" for p in scripts)
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8>"
            f"<title>heavyhaul: the paper, reproduced ({mode})</title><style>{CSS}</style>"
            f"</head><body>{''.join(parts)}\n{tags}\n<script>{JS}</script></body></html>\n")


CSS = """
body{font:15px/1.45 system-ui,sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:13px}
td,th{border:1px solid #ccc;padding:3px 6px;vertical-align:top}
th{background:#f3f3f3}
.verdict{font-weight:bold;white-space:nowrap}
figure{margin:1.5em 0;border-top:1px solid #ddd;padding-top:.5em}
figure img{max-width:100%;height:auto}
figure.explore img{cursor:crosshair}
figcaption{font-size:13px;color:#444}
code{font-size:12px;background:#f6f6f6;padding:0 2px}
.views canvas{border:1px solid #ccc;margin:4px 4px 0 0;background:#fff}
.views .what{font-weight:bold;margin:.4em 0 0}
.meta{color:#555}
"""

JS = r"""
(function(){
function near(d, fx, fy){
  var a=d.axes, X=a.xlim, Y=a.ylim;
  var x=X[0]+(fx-a.left)/(a.right-a.left)*(X[1]-X[0]);
  var y=Y[0]+(a.bottom-fy)/(a.bottom-a.top)*(Y[1]-Y[0]);
  var best=null, bd=Infinity, sx=Math.abs(X[1]-X[0])||1, sy=Math.abs(Y[1]-Y[0])||1;
  d.points.forEach(function(p){
    var e=Math.pow((p.x-x)/sx,2)+(d.kind==='map'?Math.pow((p.y-y)/sy,2):0);
    if(e<bd){bd=e;best=p;}
  });
  return best;
}
function plot(cv, xs, ys, title, xl, yl, dots, ys2){
  var c=cv.getContext('2d'), W=cv.width, H=cv.height, L=46, T=20, R=8, B=34;
  c.clearRect(0,0,W,H); c.fillStyle='#fff'; c.fillRect(0,0,W,H);
  var all=ys.concat(ys2||[]).filter(isFinite), xx=xs.filter(isFinite);
  c.fillStyle='#000'; c.font='11px sans-serif'; c.fillText(title,L,13);
  if(!xx.length||!all.length){c.fillText('no data',W/2-20,H/2);return;}
  var x0=Math.min.apply(null,xx), x1=Math.max.apply(null,xx), y0=Math.min.apply(null,all), y1=Math.max.apply(null,all);
  if(x1===x0){x0-=1e-9+Math.abs(x0)*0.01;x1+=1e-9+Math.abs(x1)*0.01;}
  if(y1===y0){y0-=1e-9+Math.abs(y0)*0.01;y1+=1e-9+Math.abs(y1)*0.01;}
  var pw=W-L-R, ph=H-T-B;
  function px(v){return L+(v-x0)/(x1-x0)*pw;} function py(v){return T+ph-(v-y0)/(y1-y0)*ph;}
  c.strokeStyle='#999'; c.strokeRect(L,T,pw,ph);
  c.fillText(x0.toPrecision(3),L,T+ph+13); var t1=x1.toPrecision(3); c.fillText(t1,W-R-c.measureText(t1).width,T+ph+13);
  c.fillText(xl,L+pw/2-c.measureText(xl).width/2,H-4);
  c.fillText(y1.toPrecision(3),2,T+9); c.fillText(y0.toPrecision(3),2,T+ph);
  c.save(); c.translate(12,T+ph/2+c.measureText(yl).width/2); c.rotate(-Math.PI/2); c.fillText(yl,0,0); c.restore();
  function line(ys,col){c.strokeStyle=col; c.beginPath(); var s=false;
    for(var i=0;i<xs.length;i++){ if(!isFinite(ys[i])){s=false;continue;} if(!s){c.moveTo(px(xs[i]),py(ys[i]));s=true;} else c.lineTo(px(xs[i]),py(ys[i])); }
    c.stroke();}
  if(dots){ c.fillStyle='#c0392b'; for(var i=0;i<xs.length;i++){ c.beginPath(); c.arc(px(xs[i]),py(ys[i]),2.5,0,7); c.fill(); } }
  else { line(ys,'#1f618d'); if(ys2&&ys2.length) line(ys2,'#d35400'); }
}
function show(fig, d, p){
  var v=fig.querySelector('.views'); v.hidden=false;
  var where=d.x_name+' = '+p.x.toPrecision(6)+(d.kind==='map'?', '+d.y_name+' = '+p.y.toPrecision(6):'');
  v.querySelector('.what').textContent=where+': '+p.label+(p.changed?' (not converged: changes at dt/2)':'')+
    ', exponent '+(p.lyapunov===null?'-':p.lyapunov.toPrecision(3))+' 1/s'+
    (p.peak_force!=null?', peak coupler force '+(p.peak_force/1e6).toPrecision(3)+' MN':'')+'; '+p.status;
  var sx=p.strobe.map(function(s){return s[0];}), sy=p.strobe.map(function(s){return s[1];});
  plot(v.querySelector('.poincare'), sx, sy, 'Poincare map (strobe points)', d.coords[0]+' (m)', d.coords[1]+' (m/s)', true);
  plot(v.querySelector('.phase'), p.q0, p.v0, 'phase plane (the next periods)', d.coords[0]+' (m)', d.coords[1]+' (m/s)', false);
  plot(v.querySelector('.history'), p.t, p.q0, 'time history: '+d.coords[0]+(p.q1.length?' and '+d.coords[2]:''), 't (s)', 'm', false, p.q1);
  fig.dataset.shown=where;
}
document.querySelectorAll('figure.explore').forEach(function(fig){
  var d=(window.HH||{})[fig.dataset.name]; var img=fig.querySelector('img');
  if(!d){console.error('no explorer data for '+fig.dataset.name);return;}
  img.addEventListener('click', function(ev){
    var r=img.getBoundingClientRect();
    var p=near(d,(ev.clientX-r.left)/r.width,(ev.clientY-r.top)/r.height);
    if(p) show(fig,d,p);
  });
});
})();
"""
