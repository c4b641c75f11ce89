"""A run's Result as Jupyter shows it: :class:`RunResult`, what ``vscmg.run`` returns."""

from __future__ import annotations

from pathlib import Path

from vscmg.results.recording import Result


class RunResult(Result):
    """A Result with a Jupyter view (``_repr_html_``): the run's set, its overrides, key figures,
    warnings and response figure."""

    def _repr_html_(self) -> str:
        """Jupyter's view of a run: its settings, its key figures and the response figure."""
        import base64
        import html
        import tempfile

        from vscmg.results.files import summarize
        from vscmg.results.plots import response_figure

        summary = summarize(self)
        shown = ("attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_deg_s",
                 "min_singularity_measure_Nms", "power_tracking_error_max_W", "momentum_drift_rel", "wall_time_s")
        def cell(key: str) -> str:
            value = summary.get(key)
            if key == "settling_time_s" and value is None:
                return "not settled"
            return html.escape(f"{value:.4g}" if isinstance(value, float) else str(value))

        rows = "".join(f"<tr><td>{k}</td><td>{cell(k)}</td></tr>" for k in shown if k in summary)
        title = html.escape(f"{self.meta.get('parameter_set') or 'run'}: {len(self.data)} rows, t = "
                            f"{float(self.data['time'][0]):g} .. {float(self.data['time'][-1]):g} s"
                            + ("" if summary.get("completed", True) else " (incomplete)"))
        overrides = html.escape(", ".join(f"{k}={v}" for k, v in (self.meta.get("overrides") or {}).items()))
        with tempfile.TemporaryDirectory() as tmp:
            figure = base64.b64encode(response_figure(self, Path(tmp) / "response.png").read_bytes()).decode()
        warnings = "".join(f"<li>{html.escape(w)}</li>" for w in summary.get("warnings", []))
        return (f"<div><b>{title}</b>" + (f"<br>set: {overrides}" if overrides else "")
                + f"<table>{rows}</table>" + (f"<ul>{warnings}</ul>" if warnings else "")
                + f'<img src="data:image/png;base64,{figure}" style="max-width:100%"></div>')
