"""The HTML report of the committed quick reference (what `iocbench reproduce --profile quick` ends with):
drawing single figures (`figures.save`: one layout, one render per file) and the whole build with the
figures drawn in this process or by a pool of forked processes (iocbench.report.figurepool).

Nothing comes from the figure cache: the build runs with ``cache=False`` and single figures bypass it.
"""

import tempfile
from pathlib import Path


def _quick_reference():
    try:
        from iocbench.report.reproduce import load_frames, reference_root, report_studies
    except ImportError as exc:
        raise NotImplementedError(f"report not available: {exc}") from None
    root = reference_root("quick")
    if not (root / "MANIFEST.sha256").is_file():
        raise NotImplementedError("no committed quick reference in this checkout")
    return load_frames("quick", root, reference=True), report_studies("quick")


class ReportFigure:
    """One paper figure from the quick reference's rows, drawn and saved (SVG and PNG)."""

    params = (["compare", "theta", "transfer_N", "literal_settings"],)
    param_names = ["figure"]
    timeout = 300
    number = 1
    repeat = (1, 5, 60.0)
    warmup_time = 0

    def setup(self, name):
        from iocbench.report import figures as F
        from iocbench.report.registry import Context, get_figure

        frames, studies = _quick_reference()
        study = next((s for s in studies if name in s.report.get("figures", [])), None)
        if study is None:
            raise NotImplementedError(f"figure {name!r} is not in the quick reproduction")
        role = study.report["role"]
        self.rows, self.ctx = frames[role], Context(frames, role)
        self.fn, self.save = get_figure(name).fn, F.save
        self.dir = Path(tempfile.mkdtemp(prefix="asv-report-figure-"))
        self.draw()  # styles, registry and fonts loaded outside the timing

    def draw(self):
        fig = self.fn(self.rows, self.ctx)
        figs = fig.values() if isinstance(fig, dict) else [fig]
        for k, f in enumerate(figs):
            self.save(f, self.dir / f"f{k}")

    def time_draw_and_save(self, name):
        self.draw()


class ReportBuild:
    """The whole quick-reference report (figures, leaderboard, claims, tables), cache off."""

    params = ([1, 2],)
    param_names = ["workers"]
    timeout = 900
    number = 1
    repeat = (1, 2, 120.0)
    warmup_time = 0

    def setup(self, workers):
        from iocbench.report.html import build_report

        self.frames, self.studies = _quick_reference()
        self.build = build_report
        self.out = Path(tempfile.mkdtemp(prefix="asv-report-build-")) / "report.html"

    def time_build(self, workers):
        self.build(self.frames, self.out, studies=self.studies, cache=False, workers=workers)
