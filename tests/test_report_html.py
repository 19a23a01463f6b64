"""The report's HTML is rendered from templates and reads well: header with the verdict counts, a table of
contents, method labels instead of ids, 3 significant digits, key=value parameters, no empty columns,
long tables collapsed."""

import re

from report_fixtures import fabricated_frames

from iocbench.report.html import build_report, verdict_summary
from iocbench.report.tables import fmt_number, key_values, table_model


def test_cells_are_readable():
    assert fmt_number(0.000123456) == "0.000123" and fmt_number(3.0) == "3" and fmt_number(float("nan")) == "–"
    assert key_values('{"E": 2, "beta": 0.015, "solver": "varpro"}') == "E=2, beta=0.015, solver=varpro"
    import pandas as pd

    t = table_model(pd.DataFrame({"method": ["ttd-ioc"] * 13, "x": [1.23456] * 13, "empty": [""] * 13}))
    assert t["columns"] == ["method", "x"] and t["rows"][0][1]["text"] == "1.23" and t["collapsed"]


def test_report_header_toc_and_sections(tmp_path):
    frames = fabricated_frames(True)
    html = build_report(frames, tmp_path / "r.html", extra_provenance={"profile": "quick"}).read_text()
    head = html[html.index("<header") : html.index("</header>")]
    assert "quick" in head and "abc" in head  # profile and the commit of the rows
    assert re.search(r"\b(1 holds|\d+ hold)\b", head) and "not hold" in head
    assert not re.search(r"\b([02-9]|\d\d+) holds\b", head)  # "2 hold", never "2 holds"
    toc = re.findall(r'<nav class="toc".*?</nav>', html, re.S)[0]
    for anchor in re.findall(r'href="#([^"]+)"', toc):
        assert f'id="{anchor}"' in html, anchor
    studies = html[html.index('id="study-') : html.index('id="performance"')]
    assert "ttd-ioc</td>" not in studies and "TTD-IOC</td>" in studies  # labels, not ids, in result tables
    assert "one seed</td>" not in html
    assert '<details class="table">' in html  # the long transfer table is collapsed (printed in full)
    assert "max-height:70vh" not in html and 'class="scroll"' not in html  # no table in a box shorter than itself
    assert "<script" not in html and "http://" not in html and "https://" not in html
    order = [html.index(f'id="{s}"') for s in ("claims-section", "study-sliding", "study-compare", "performance")]
    assert order == sorted(order)


def test_verdict_summary_counts_every_verdict():
    import pandas as pd

    claims = pd.DataFrame({"verdict": ["holds", "holds", "partly", "no data"]})
    assert verdict_summary(claims) == "4 claims: 2 hold, 1 partly, 0 do not hold, 1 no data"


def test_summary_table_shows_the_study_metrics_numeric_as_medians_and_labels_as_counts():
    """A study's [report] metrics pick the table's columns; text columns are counted, not averaged."""
    import pandas as pd

    from iocbench.report.tables import summary_table

    rows = pd.DataFrame(
        {
            "status": ["ok"] * 4,
            "evaluated_on": ["test"] * 4,
            "method": ["a", "a", "b", "b"],
            "test_error": [1.0, 3.0, 10.0, 30.0],
            "sel_at_edge": ["high", "", "low", "low"],
            "sel_value": ["0.15", "0.45", None, "0.3"],
        }
    )
    table = summary_table(rows, ["method"], ["test_error", "sel_at_edge", "sel_value", "not_a_column"]).set_index(
        "method"
    )
    assert list(table.columns[:3]) == ["median test_error", "sel_at_edge", "median sel_value"]
    assert table.loc["a", "median test_error"] == 2.0 and table.loc["b", "median sel_value"] == 0.3
    assert table.loc["a", "sel_at_edge"] == "high x1" and table.loc["b", "sel_at_edge"] == "low x2"
    assert "not_a_column" not in table.columns and (table["seeds"] == 2).all()


def test_a_claims_verdict_line_shows_a_short_headline_of_what_was_measured():
    from iocbench.report.html import _claim_rows, headline

    long = "median TTD vs spIOC; theta_m1: 2.08e-15 vs 0.124 (partly: 1 wins, 0 ties, 0 losses of 1 pairs); theta_m2: 1"
    assert headline(long) == "median TTD vs spIOC; theta_m1: 2.08e-15 vs 0.124 (partly: 1 wins, 0 …"
    assert headline("12 cells, no group with 3 seeds") == "12 cells, no group with 3 seeds"
    import pandas as pd

    # the rows are read by name; p and its Holm-adjusted value have their own column, any further column is
    # listed under the rule
    rows = _claim_rows(pd.DataFrame([{"id": "x", "claim": "c", "measured": long, "verdict": "partly", "basis": "b",
                                      "p": 0.004, "p_holm": 0.0123, "n_pairs": 7, "empty": ""}]))  # fmt: skip
    assert rows[0]["measured"] == long and rows[0]["extra"] == [{"name": "n_pairs", "value": "7"}]
    assert rows[0]["p"] == "0.004 (0.0123)"
