#!/usr/bin/python3
"""Writes the self-contained validation report (figures embedded) from results.json.

usage: report.py RESULTS.json WORK_DIR CASES_DIR OUT.html

WORK_DIR/NAME holds each case's outputs (figures as PNG); CASES_DIR/NAME its inputs, its
criteria and its README.md (the literate part: what the paper says, how we test it, what we
found). Standard library only, so it runs with any python3.
"""
import base64
import html
import json
import os
import re
import sys


def markdown(text):
    """A small Markdown subset: headings, paragraphs, lists, code spans and blocks."""
    out, para, in_code, in_list = [], [], False, False

    def inline(s):
        s = html.escape(s)
        s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
        s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
        return re.sub(r"\*([^*]+)\*", r"<i>\1</i>", s)

    def flush():
        nonlocal para
        if para:
            out.append("<p>" + inline(" ".join(para)) + "</p>")
            para = []

    for line in text.splitlines():
        if line.startswith("```"):
            flush()
            out.append("</pre>" if in_code else "<pre>")
            in_code = not in_code
            continue
        if in_code:
            out.append(html.escape(line))
            continue
        m = re.match(r"^(#+)\s+(.*)", line)
        if m:
            flush()
            level = min(len(m.group(1)) + 2, 6)
            out.append(f"<h{level}>{inline(m.group(2))}</h{level}>")
        elif re.match(r"^\s*[-*]\s+", line):
            flush()
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append("<li>" + inline(re.sub(r"^\s*[-*]\s+", "", line)) + "</li>")
        elif not line.strip():
            flush()
            if in_list:
                out.append("</ul>")
                in_list = False
        else:
            para.append(line.strip())
    flush()
    if in_list:
        out.append("</ul>")
    return "\n".join(out)


def fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float) and (abs(v) >= 1e4 or (v != 0 and abs(v) < 1e-3)):
        return f"{v:.4e}"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def main():
    results_path, work_dir, cases_dir, out_path = sys.argv[1:5]
    with open(results_path) as f:
        results = json.load(f)
    colour = {"pass": "#2e7d32", "fail": "#c62828", "info": "#1565c0", "skipped": "#757575"}
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>enduring validation report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
        ".st{color:white;padding:2px 8px;border-radius:4px}img{max-width:100%}"
        "pre{background:#f5f5f5;padding:6px;overflow-x:auto}</style></head><body>",
        "<h1>enduring validation report</h1>",
        f"<p>tier <b>{html.escape(results.get('tier', '?'))}</b>, enduring "
        f"{html.escape(results.get('version', '?'))} (git {html.escape(results.get('git_sha', '?'))}),"
        f" {fmt(results.get('seconds'))} s</p>",
        "<p>Reproduces the results of <i>Evolution of enduring contacts and stress relaxation in a "
        "dense granular medium</i>. Each case states its criteria (value, tolerance and where the "
        "tolerance comes from) before it runs; see each case's folder under validation/cases/.</p>",
        "<h2>Summary</h2><table><tr><th>case</th><th>claim</th><th>paper</th><th>status</th>"
        "<th>seconds</th></tr>",
    ]
    for c in results["cases"]:
        st = c["status"]
        parts.append(
            f"<tr><td><a href='#{c['name']}'>{c['name']}</a></td><td>{html.escape(c.get('claim', ''))}</td>"
            f"<td>{html.escape(c.get('paper', ''))}</td><td><span class='st' style='background:{colour.get(st, '#000')}'>{st}</span></td>"
            f"<td>{fmt(c.get('seconds'))}</td></tr>")
    parts.append("</table>")
    for c in results["cases"]:
        name, st = c["name"], c["status"]
        parts.append(f"<h2 id='{name}'>{name} <span class='st' style='background:{colour.get(st, '#000')}'>{st}</span></h2>")
        parts.append(f"<p><b>Claim</b>: {html.escape(c.get('claim', ''))} ({html.escape(c.get('paper', ''))})</p>")
        if c.get("reason"):
            parts.append(f"<p><b>Skipped</b>: {html.escape(c['reason'])}</p>")
        readme = os.path.join(cases_dir, name, "README.md")
        if os.path.exists(readme):
            with open(readme) as f:
                parts.append(markdown(f.read()))
        if c.get("criteria"):
            parts.append("<table><tr><th>criterion</th><th>value</th><th>error</th><th>target</th>"
                         "<th>tolerance</th><th>kind</th><th>source of tolerance</th><th>pass</th></tr>")
            for k in c["criteria"]:
                parts.append(
                    f"<tr><td>{html.escape(k['name'])}</td><td>{fmt(k['value'])}</td><td>{fmt(k['error'])}</td>"
                    f"<td>{fmt(k['target'])}</td><td>{fmt(k['tolerance'])}</td><td>{k.get('kind', '')}</td>"
                    f"<td>{html.escape(k.get('source', ''))}</td><td>{'yes' if k['pass'] else '<b>NO</b>'}</td></tr>")
            parts.append("</table>")
        extra = {k: v for k, v in c.get("values", {}).items()
                 if k not in {x["name"] for x in c.get("criteria", [])}}
        if extra:
            parts.append("<p>Other measured values:</p><table><tr><th>quantity</th><th>value</th><th>error</th></tr>")
            for k, (v, e) in sorted(extra.items()):
                parts.append(f"<tr><td>{html.escape(k)}</td><td>{fmt(v)}</td><td>{fmt(e)}</td></tr>")
            parts.append("</table>")
        for n in c.get("notes", []):
            parts.append(f"<p>{html.escape(n)}</p>")
        case_work = os.path.join(work_dir, name)
        if os.path.isdir(case_work):
            for png in sorted(p for p in os.listdir(case_work) if p.endswith(".png")):
                with open(os.path.join(case_work, png), "rb") as f:
                    data = base64.b64encode(f.read()).decode()
                parts.append(f"<figure><img src='data:image/png;base64,{data}'><figcaption>{html.escape(png)}</figcaption></figure>")
        inputs = os.path.join(cases_dir, name)
        if os.path.isdir(inputs):
            files = sorted(p for p in os.listdir(inputs) if p.endswith((".prm", ".txt")))
            for p in files:
                with open(os.path.join(inputs, p)) as f:
                    parts.append(f"<details><summary>input {html.escape(p)}</summary><pre>{html.escape(f.read())}</pre></details>")
        if c.get("git_sha"):
            parts.append(f"<p><small>run with enduring {html.escape(c.get('version', ''))} "
                         f"(git {html.escape(c['git_sha'])}), tier {html.escape(c.get('tier', ''))}, "
                         f"{fmt(c.get('seconds'))} s</small></p>")
    parts.append("</body></html>")
    tmp = out_path + ".part"
    with open(tmp, "w") as f:
        f.write("\n".join(parts))
    os.replace(tmp, out_path)


if __name__ == "__main__":
    main()
