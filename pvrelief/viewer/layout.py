"""The viewer's page: a toolbar, a drawer of controls (shading, combination) and the server-rendered view.

Built by :func:`build_ui` for a :class:`pvrelief.viewer.app.ReliefViewer`; every value a control sends
is checked by :mod:`pvrelief.viewer.checks` before it is applied.
"""

from __future__ import annotations

from pvrelief.shading import STYLES
from pvrelief.viewer.checks import SLIDER_RANGES
from pvrelief.viewer.session import LITSPHERE_SETS

# JPEG quality of the full picture (the quick ones while a slider moves are the application's).
STILL_QUALITY = 92


def build_ui(server, render_window, *, scales, weight_keys, on_reset):
    """Lay out the page of ``server``: a toolbar, a drawer of controls and the view of ``render_window`` (returned).

    ``scales`` are the labels of the analysis's scales, ``weight_keys`` the state keys of their weights,
    ``on_reset`` what *Reset view* calls.
    """
    from trame.ui.vuetify3 import SinglePageWithDrawerLayout
    from trame.widgets import html
    from trame.widgets import vtk as vtk_widgets
    from trame.widgets import vuetify3 as v

    with SinglePageWithDrawerLayout(server, full_height=True) as layout:
        layout.title.set_text("pvrelief: relief explorer")
        with layout.toolbar:
            v.VSpacer()
            html.Div("{{ progress_text }}", v_show="!ready", classes="text-body-2 mr-4",
                     id="progress-text", style="white-space: nowrap;")
            v.VProgressLinear(v_show="!ready", model_value=("progress_value ?? 0",),
                              indeterminate=("progress_value === null",), color="primary",
                              style="max-width: 240px;", classes="mr-4", height=6, rounded=True)
            html.Div("{{ error }}", v_show="error", classes="text-error text-body-2 mr-4")
            html.Div("{{ message }}", v_show="message", classes="text-warning text-body-2 mr-4",
                     id="message", style="max-width: 40em;")
            v.VBtn("Reset view", click=on_reset, variant="text", id="reset-camera")
            v.VBtn("PNG", id="export-png", variant="text", disabled=("!ready",),
                   click="utils.download('relief.png', trigger('export_png'), 'image/png')")
            v.VBtn("VTP", id="export-vtp", variant="text", disabled=("!ready",),
                   click="utils.download('relief.vtp', trigger('export_vtp'), 'application/octet-stream')")

        with layout.drawer as drawer:
            drawer.width = 340
            with v.VContainer(classes="pa-3", fluid=True):
                _shading_controls(v, html)
                v.VDivider(classes="my-3")
                _combine_controls(v, html, scales, weight_keys)

        with layout.content:
            with v.VContainer(fluid=True, classes="pa-0 fill-height"):
                return vtk_widgets.VtkRemoteView(
                    render_window, ref="view", id="relief-view",
                    interactive_ratio=1, interactive_quality=80, still_quality=STILL_QUALITY,
                    style="width: 100%; height: 100%;",
                )

def _shading_controls(v, html):
    html.Div("Shading (instant)", classes="text-subtitle-2 mb-2")
    v.VSelect(label="Style", v_model=("style",), id="style-select", density="compact", hide_details=True,
              items=("styles", [{"title": style.title, "value": name} for name, style in STYLES.items()]),
              classes="mb-3", disabled=("!ready",))
    v.VSelect(label="Lit-spheres", v_model=("litspheres",), items=("litsphere_items", list(LITSPHERE_SETS)),
              density="compact", hide_details=True, classes="mb-3", disabled=("!ready",))
    v.VSelect(label="Colour by", v_model=("array",), items=("array_items",), id="array-select",
              density="compact", hide_details=True, classes="mb-3", disabled=("!ready",))
    _slider(v, "lambda_", "λ: accessibility exponent", *SLIDER_RANGES["lambda_"], 0.1,
                 "Used by the accessibility and combined styles")
    _slider(v, "enhancement", "Radiance-scaling enhancement", *SLIDER_RANGES["enhancement"], 0.05,
                 "Used by the radiance scaling and combined styles")

def _combine_controls(v, html, scales, weight_keys):
    html.Div("Combination (re-runs combine)", classes="text-subtitle-2 mb-2")
    for j, (key, scale) in enumerate(zip(weight_keys, scales)):
        _slider(v, key, f"Weight of scale {j + 1}" + (f" ({scale})" if scale else ""), *SLIDER_RANGES["weight"], 0.05,
                     "The contribution of this scale; 0 removes it")
    _slider(v, "gamma", "γ: curvature attenuation", *SLIDER_RANGES["gamma"], 0.05,
                 "Exponent of the radiance-scaling attenuation (radiance scaling, combined)")
    _slider(v, "beta", "β: normal enhancement", *SLIDER_RANGES["beta"], 0.05,
                 "0 gives the base normal, 1 the fitted one (enhanced normals style)")
    v.VSwitch(label="Feature filter", v_model=("filter_on",), density="compact", hide_details=True,
              color="primary", disabled=("!ready",), id="filter-switch",
              title="Fade out features whose strength std(η)·|F(κ)| is below the range (eq. 8)")
    with html.Div(v_show="filter_on"):
        with html.Div(classes="d-flex text-caption"):
            html.Span("strength std(η)·|F(κ)|, 1 / length")
            v.VSpacer()
            html.Span("{{ Number(filter_range[0]).toPrecision(3) }} – "
                      "{{ Number(filter_range[1]).toPrecision(3) }}", classes="font-weight-medium")
        v.VRangeSlider(v_model=("filter_range",), min=0, max=("filter_max",), step=("filter_max / 200",),
                       disabled=("!ready",), density="compact", hide_details=True, id="filter-range",
                       color="primary", classes="mb-2")
    html.Div("last combine: {{ combine_ms }} ms (runs: {{ combine_count }})", v_show="ready",
             classes="text-caption text-medium-emphasis", id="combine-timing")

def _slider(v, key, label, low, high, step, hint):
    from trame.widgets import html

    with html.Div(classes="d-flex text-caption", title=hint or ""):
        html.Span(label)
        v.VSpacer()
        html.Span(f"{{{{ Number({key}).toFixed(2) }}}}", classes="font-weight-medium")
    v.VSlider(v_model=(key,), min=low, max=high, step=step, density="compact", hide_details=True,
              disabled=("!ready",), id=f"slider-{key}", color="primary", classes="mb-1")
