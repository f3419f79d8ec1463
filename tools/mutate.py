"""``make mutate``: one-line mutations of the source, each run against the tests that
should catch it.

Every mutation is applied to a temporary copy of the package (never to the work
tree), and the tests it names run against that copy (``PYTHONPATH``). A mutation is
*caught* when those tests fail. The run prints caught / not caught for each and
exits non-zero if any is not caught, or if the tests fail on the unmutated copy
(then a catch would mean nothing).

The unmutated copy runs every named test first, which also warms its Numba caches
(kept beside its sources); each mutation then runs in a fresh copy of that warm tree,
so only what the mutation touches recompiles (``heavyhaul.integrate._cache`` drops
the kernels that inline a changed force law or step). ``--jobs`` mutations run at
once (default: the cores).

Usage: ``python tools/mutate.py [--list] [--only NAME ...] [--jobs N] [--keep]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to src/heavyhaul
    old: str  # must occur exactly once in the file
    new: str
    tests: tuple[str, ...]  # pytest node ids (relative to tests/)
    why: str


M = Mutation
MUTATIONS = [
    # --- force laws -----------------------------------------------------------------------
    M("eq8-rate-factor", "models/elements.py",
      "dyn = fexp(p, -p[o + Q_G3] * _spow(p, sv * w / p[o + Q_VMAX], p[o + Q_R]))", "dyn = 1.0",
      ("test_energy.py::test_energy_balance",),
      "Eq. 8 without its rate factor: the energy books, with the law written apart, must see it"),
    M("eq8-branch", "models/elements.py",
      "q = Q_LOAD if sx == sv else Q_UNLOAD", "q = Q_UNLOAD if sx == sv else Q_LOAD",
      ("test_elements.py::test_eq8_sharp_table1",), "sharp switch on the wrong branch"),
    M("lane-exp-coefficient", "models/lanemath.py",
      "    q = q * r + 1.0 / 5040.0", "    q = q * r + 1.0 / 5000.0",
      ("test_lanemath.py",), "the lanes' exp polynomial off in one coefficient"),
    M("lane-forcing-phase", "integrate/lanes.py",
      "                    i = PH[pl] + c",
      "                    i = PH[pl]",
      ("test_lanes.py",), "the lanes' forcing read at the step's start for every stage"),
    M("gpu-transpose", "integrate/gpu.py",
      "np.ascontiguousarray(np.asarray(pts.PS[sl], dtype=np.float64).T),",
      "np.ascontiguousarray(np.asarray(pts.PS[sl], dtype=np.float64).reshape(-1, hi - lo)),",
      ("test_gpu.py",), "parameters reshaped, not transposed, onto the device"),
    M("gpu-column", "integrate/gpu.py", "col(PST[:, j])", "col(PST[:, 0])",
      ("test_gpu.py",), "every GPU thread reads point 0's parameters"),
    M("gpu-chunk-offset", "integrate/gpu.py",
      "            a[lo:hi] = d.copy_to_host()", "            a[:hi - lo] = d.copy_to_host()",
      ("test_gpu.py",), "each chunk's results written over the first chunk's rows"),
    M("gpu-twin-state", "integrate/gpu.py", "        zs = zs_[:ns]", "        zs = s_[:ns]",
      ("test_gpu.py",), "the twin shares the trajectory's element state on the device"),
    M("gpu-not-wired", "sweep/local.py", '    if kernel == "gpu":', "    if False:",
      ("test_gpu.py",), "orbit_diagram(device='cuda') runs on the CPU"),
    M("lane-compile-silent", "integrate/lanes.py",
      "    if mod not in _noted and cold(mod.__file__):",
      "    if False:",
      ("test_lanes.py",), "a lane kernel compiles for minutes without saying so"),
    M("lane-period-shared", "integrate/lanes.py",
      "                END[l] = kk + NPER[l]",
      "                END[l] = kk + NPER[0]",
      ("test_lanes.py",), "every lane's period ends at the first lane's steps per period"),
    M("lane-table-shared", "integrate/lanes.py",
      "                TAB[hh, l, i] = math.sin(math.pi * i / NPER[l] + phi)",
      "                TAB[hh, l, i] = math.sin(math.pi * i / NPER[0] + phi)",
      ("test_lanes.py",), "every lane's forcing tabled on the first lane's step grid"),
    M("eq8-blend-sign", "models/elements.py",
      "wgt = 0.5 * (1.0 + ftanh(p, sx * w / p[o + Q_VEPS]))",
      "wgt = 0.5 * (1.0 + ftanh(p, w / p[o + Q_VEPS]))",
      ("test_elements.py::test_eq8_smooth_blend_is_the_spec_formula",),
      "smooth blend loads on V > 0 in draft too"),
    M("eq8-solid-stop", "models/elements.py",
      "over = s - p[o + Q_TRAVEL]", "over = s - 1.5 * p[o + Q_TRAVEL]",
      ("test_impact.py::test_impact_figures_of_the_readme",), "solid stop at the wrong travel"),
    M("contact-draft-offset", "models/elements.py",
      "        n = p[o + C_KN] * (u + d) + p[o + C_CC] * w\n        if n > 0.0",
      "        n = p[o + C_KN] * (u - d) + p[o + C_CC] * w\n        if n > 0.0",
      ("test_elements.py::test_contact_three_zones",), "draft contact measured from +d"),
    M("contact-no-adhesion", "models/elements.py",
      "if n < 0.0 and p[o + C_NOADH] != 0.0:", "if n > 0.0 and p[o + C_NOADH] != 0.0:",
      ("test_elements.py::test_contact_no_adhesion_clips_pull",), "no_adhesion clips the push"),
    M("contact-stiffness-pack", "models/chain.py",
      'P["Kc"] / cospsi,', 'P["Kc"],', ("test_elements.py::test_contact_three_zones",),
      "Eq. 6 without its 1/cos(psi)"),
    M("envelope-upper-clip", "models/elements.py",
      "    if f > hi:\n        return hi", "    if f > hi:\n        return f",
      ("test_gears.py::test_envelope_force_state_stays_between_its_envelopes_and_converges",),
      "envelope force not clipped to the loading envelope"),
    M("envelope-bounds-scaled", "models/elements.py",
      "    bl = _branch(p, o + Q_LOAD, s, dyn) + solid", "    bl = 1.1 * _branch(p, o + Q_LOAD, s, dyn) + solid",
      ("test_gears.py::test_envelope_force_state_stays_between_its_envelopes_and_converges",),
      "envelope clipped to a loading envelope 10 % off Eq. 8 (bounds and clip wrong alike)"),
    M("envelope-commit", "models/elements.py",
      "    s[so + ES_F] = f\n    s[so + ES_U] = u\n\n\n@njit(inline=\"always\")\ndef envelope_state_scale(",
      "    s[so + ES_F] = f\n\n\n@njit(inline=\"always\")\ndef envelope_state_scale(",
      ("test_energy.py::test_energy_balance",),
      "envelope commits its force but not its elongation: the energy books must see it"),
    # --- switching, event location, interpolation -------------------------------------
    M("switch-free-draft", "models/elements.py",
      "return u - d if k == 0 else u + d", "return u - d if k == 0 else u - d",
      ("test_sections.py::test_impact_section_matches_the_reference",),
      "the event method never sees a draft contact entry"),
    M("event-no-split", "integrate/kernels.py",
      "        if first < 1.0:\n            rk4_step(tc, hc,",
      "        if first < 0.0:\n            rk4_step(tc, hc,",
      ("test_kernels.py::test_orders_across_switches_against_reference",),
      "the event step switches the branch but does not split the step: first order"),
    M("event-locate-smoothstep", "integrate/kernels.py",
      "um, wm = _uw_hermite(mid, rem, y, wk.k1, wk.y1, wk.f1, n, ai, bi)",
      "um, wm = _uw_hermite(mid, 0.0, y, wk.k1, wk.y1, wk.f1, n, ai, bi)",
      ("test_step.py::test_default_step_agrees_with_reference",),
      "event location on a cubic without the end slopes: the order falls; the default-step "
      "bound (8e-6 m; it was 1e-4) sees it"),
    M("hermite-generic", "integrate/kernels.py",
      "return ((2 * t3 - 3 * t2 + 1) * y0[j] + (t3 - 2 * t2 + th) * h * f0[j]",
      "return ((2 * t3 - 3 * t2 + 1) * y0[j] + (t3 - 2 * t2 + th) * f0[j]",
      ("test_sections.py::test_crossings_are_located_inside_the_step_at_fourth_order",),
      "generic Hermite interpolant without the step size"),
    M("hermite-generated", "integrate/codegen.py",
      '"    return ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + th) * h * f0"',
      '"    return ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + th) * f0"',
      ("test_sections.py::test_crossings_are_located_inside_the_step_at_fourth_order",),
      "generated Hermite interpolant without the step size (the fast path alone)"),
    M("generated-drive-sign", "integrate/codegen.py",
      'acc[b].append(f"+ f{e}")', 'acc[b].append(f"- f{e}")',
      ("test_kernels.py::test_rk4_order_on_linear_chain",),
      "generated right-hand side pushes node b the wrong way"),
    M("model-slot", "model.py",
      "            p[f] = float(value)", "            p[0] = float(value)",
      ("test_model.py::test_a_sweep_writes_the_value_into_its_slot",),
      "a Model sweep writes every value into the element's first field"),
    # --- Lyapunov twin ----------------------------------------------------------------
    M("twin-generic-log", "integrate/sections.py",
      "                        acc += math.log(dist / op.d0)",
      "                        acc += 0.5 * math.log(dist / op.d0)",
      ("test_sections.py::test_linear_forced_oscillator_is_1P_with_its_decay_rate",),
      "generic twin's log growth halved"),
    M("twin-generated-renorm", "integrate/codegen.py",
      '"                    r = d0 / dist"', '"                    r = 1.0"',
      ("test_sections.py::test_linear_forced_oscillator_is_1P_with_its_decay_rate",),
      "generated twin never renormalised"),
    M("twin-merged", "integrate/sections.py",
      "                        acc += math.log(floor / op.d0)", "                        acc += 0.0",
      ("test_sections.py::test_a_twin_that_merges_to_rounding_is_strong_contraction_not_divergence",),
      "a merged twin counts as no contraction"),
    # --- labels, step rule, outputs -----------------------------------------------------
    M("label-unresolved", "analysis/orbit.py",
      "        return LABEL_UNRESOLVED\n    return LABEL_QP", "        return LABEL_QP\n    return LABEL_QP",
      ("test_sections.py::test_a_transient_that_has_not_decayed_is_unresolved",),
      "a decaying transient called quasi-periodic"),
    M("step-stiff-factor", "integrate/step.py",
      "STIFF_FACTOR = 2.0", "STIFF_FACTOR = 2.5", ("test_step.py::test_default_step_by_hand",),
      "default step off the stated rule"),
    M("a-car", "models/chain.py",
      '2 * P["Mv"] if name == "a_car" else 1.0', 'P["Mv"] if name == "a_car" else 1.0',
      ("test_energy.py::test_the_laws_here_are_the_laws_the_code_reports",), "Eq. 9 without its 2"),
    M("impact-reduced-mass", "analysis/impact.py",
      'mu = Mv if target == "barrier" else Mv * mt / (Mv + mt)', 'mu = Mv',
      ("test_impact.py::test_impact_energy_goes_into_the_gear_and_the_loop_follows_the_characteristic",),
      "wagon-to-wagon energy with the full mass"),
    M("cache-guard-user-dir", "integrate/_cache.py",
      "    if config.CACHE_DIR:", "    if False:",
      ("test_cache.py::test_cache_guard_drops_stale_kernels_wherever_numba_keeps_them",),
      "stale kernels under NUMBA_CACHE_DIR survive a change of the force laws"),
    M("envelope-twin-rescale", "integrate/sections.py",
      "                zs[so + i] = s[so + i] + (zs[so + i] - s[so + i]) * factor",
      "                zs[so + i] = zs[so + i]",
      ("test_gears.py::test_envelope_exponent_does_not_depend_on_the_strobe_phase",),
      "the twin's gear force state is not renormalised with the rest"),
    M("cli-changed-labels", "cli/orbit.py",
      'changed = r[param].values[r["label_changed"].values]', "changed = r[param].values[:0]",
      ("test_cli.py::test_orbit_diagram_cli_with_check_step_and_plot",),
      "the command says no label changed at half the step"),
    # --- checkpoint and resume ----------------------------------------------------------
    M("resume-recomputes", "sweep/resume.py",
      'keep = old["status"].values.astype(str) != "not computed"',
      'keep = np.zeros(len(values), dtype=bool)',
      ("test_cli.py::test_a_killed_sweep_resumes_from_its_file",),
      "resume recomputes every point"),
    M("resume-element-state", "sweep/resume.py",
      '            out["yend"][j, m:] = old["element_state_end"].values[j]', "            pass",
      ("test_sweep.py::test_a_resumed_continuation_takes_the_saved_gear_state",),
      "resume drops the gear force state"),
    M("resume-steps-check", "sweep/resume.py",
      'and np.array_equal(old["steps_per_period"].values, nper)),', "and True),",
      ("test_cli.py::test_resume_refuses_a_different_sweep",),
      "resume accepts a sweep at another step"),
    M("resume-check-deleted", "sweep/resume.py",
      "        if not equal:", "        if False:",
      ("test_cli.py::test_resume_refuses_a_different_sweep",),
      "resume takes any partial result"),
    M("checkpoint-skipped", "sweep/local.py",
      "                run(idx, np.repeat(y0[None], len(idx), axis=0))\n                if checkpoint:",
      "                run(idx, np.repeat(y0[None], len(idx), axis=0))\n                if False:",
      ("test_cli.py::test_a_killed_sweep_resumes_from_its_file",),
      "a fixed-seed sweep never writes its checkpoint"),
    # --- element protocol ---------------------------------------------------------------
    M("partial-solid-dropped", "models/elements.py",
      "    d[0] = bu_s + (bl_s - bu_s) * wgt + solid_s", "    d[0] = bu_s + (bl_s - bu_s) * wgt",
      ("test_element_protocol.py::test_partials_match_central_differences",),
      "the smooth gear's stiffness without the solid stop"),
    M("partial-blend-jump", "models/elements.py",
      "                 + (_branch(p, ql, s, dyn) - _branch(p, qu, s, dyn)) * wgt_w)",
      "                 )",
      ("test_element_protocol.py::test_partials_match_central_differences",),
      "dF/dw without the blend's jump term (the stiff part Floquet needs)"),
    M("partial-coulomb-sign", "models/elements.py",
      "    d[0] = p[o + C_COS] * kn + ms * sg * kn * th", "    d[0] = p[o + C_COS] * kn + ms * kn * th",
      ("test_element_protocol.py::test_partials_match_central_differences",),
      "Coulomb friction's |N| differentiated as N"),
    M("partial-envelope-state", "models/elements.py",
      "        d[0], d[1], d[2 + ES_F], d[2 + ES_U] = p[o + E_KLOCK], 0.0, 1.0, -p[o + E_KLOCK]",
      "        d[0], d[1], d[2 + ES_F], d[2 + ES_U] = p[o + E_KLOCK], 0.0, 1.0, p[o + E_KLOCK]",
      ("test_element_protocol.py::test_partials_match_central_differences",),
      "the locked gear's derivative in its stored elongation with the wrong sign"),
    M("energy-printed-share", "models/elements.py",
      "    c = p[o + C_COS] + (p[o + C_MUSIN] if p[o + C_FMODE] == 0.0 else 0.0)\n    return 0.5",
      "    c = p[o + C_COS]\n    return 0.5",
      ("test_element_protocol.py::test_energy_books_close_along_a_path",),
      "the contact's stored energy without the printed friction's conservative share"),
    M("dissipation-clipped", "models/elements.py",
      "        return -c * p[o + C_KN] * _penetration(p, o, u) * w", "        return 0.0",
      ("test_element_protocol.py::test_energy_books_close_along_a_path",),
      "a clipped contact lets its stored energy go unbooked"),
    M("transition-clipped", "models/elements.py",
      "        return FREE if k == 0 else BUFF_CLIPPED", "        return FREE if k == 0 else BUFF",
      ("test_element_protocol.py::test_switching_functions_agree_with_branches_and_transitions",),
      "a buff contact whose force turns to pull stays in buff"),
    M("reference-restart-mask", "integrate/reference.py",
      "            if t == t_start:", "            if False:",
      ("test_model.py::test_three_masses_with_slack_agree_with_the_reference",),
      "the reference misses a switch back within its first step after a restart"),
    # --- result files and figures ---------------------------------------------------------
    M("results-mode", "results.py", "        os.chmod(tmp, 0o666 & ~umask)",
      "        os.chmod(tmp, 0o600)", ("test_results.py::test_results_get_the_umasks_permissions",),
      "results written private whatever the umask"),
    M("results-stale-part", "results.py", "    _sweep_stale(path)\n", "",
      ("test_results.py::test_a_write_killed_midway_leaves_nothing_the_next_write_keeps",),
      "a killed write's temporary file stays forever"),
    M("results-csv-digits", "results.py", 'fmt="%.17g"', 'fmt="%.10g"',
      ("test_results.py::test_csv_numbers_read_back_exactly",), "CSV rounds the doubles"),
    M("plot-always-saves", "plot.py", "    if path is not None:\n        fig.savefig",
      "    if True:\n        fig.savefig",
      ("test_plot.py::test_a_figure_is_returned_and_written_only_with_a_path",),
      "a figure without a path cannot be drawn"),

    M("fit-out-checked-late", "cli/gears.py",
      '    out = check_output(out or Path(data.stem + "_fit.toml"), "--out", (".toml",))',
      '    out = out or Path(data.stem + "_fit.toml")',
      ("test_cli.py::test_a_bad_output_path_is_refused_before_any_work[fit-gear--out-proc]",),
      "fit-gear fits for seconds and then fails to write with a traceback"),
    M("probe-skipped", "results.py", "        fd, name = tempfile.mkstemp(prefix=\".heavyhaul-probe.\", dir=probe)",
      "        raise OSError",
      ("test_results.py::test_csv_numbers_read_back_exactly",),
      "every folder counts as unwritable"),

    M("interrupt-loses-rows", "simulation.py",
      "    except KeyboardInterrupt:\n        row, step = counts[2], counts[3]",
      "    except ZeroDivisionError:\n        row, step = counts[2], counts[3]",
      ("test_simulation.py::test_ctrl_c_keeps_the_rows_computed_and_exits_130",),
      "Ctrl-C on simulate loses every row computed"),

    M("gear-travel-check", "gears.py",
      "    if travel is not None and not (isinstance(travel, (int, float)) and math.isfinite(travel)",
      "    if False and not (isinstance(travel, (int, float)) and math.isfinite(travel)",
      ("test_gears.py::test_gear_info_refuses_a_travel_that_is_no_stroke",),
      "gear-info prints an absorption ratio for a negative travel"),

    M("help-markup", "cli/__init__.py",
      "                  rich_markup_mode=None,  # help texts say [params], [default: x] literally\n",
      "", ("test_cli.py::test_help_says_what_it_means_and_there_is_a_version",),
      "help texts lose their [params] and [default: ...] to rich markup"),

    M("plot-impact-refused", "cli/plot.py", '    if a.get("kind") == "impact_test":',
      "    if False:", ("test_cli.py::test_plot_draws_any_result_and_refuses_anything_else",),
      "plot refuses an impact-test result"),

    M("default-step-not-refined", "simulation.py",
      "    if (default_dt and rate * dt > RK4_STABILITY and status == \"ok\" and len(_refined) < 3",
      "    if (default_dt and rate * dt > RK4_STABILITY and status == \"ok\" and len(_refined) < 0",
      ("test_simulation.py::test_a_default_step_never_warns_about_itself",),
      "the default step warns about itself (twocar)"),

    M("fit-header-units", "analysis/fit.py", '"x": {"m": 1.0, "mm": 1e-3, "cm": 1e-2}',
      '"x": {"m": 1.0, "mm": 1.0, "cm": 1e-2}',
      ("test_fit.py::test_header_units_are_read_and_unknown_ones_refused",),
      "a record in mm is fitted as metres"),

    M("orbit-markers-tiny", "plot.py",
      "    ms = float(np.clip(40.0 / np.sqrt(max(len(x), 1)), 1.2, 4.0))", "    ms = 1.2",
      ("test_plot.py::test_an_orbit_diagram_of_few_points_is_legible",),
      "an orbit diagram of a few values draws one-pixel dots"),

    M("cli-eager-imports", "cli/simulate.py", "from ..errors import ParameterError\n",
      "from ..errors import ParameterError\nfrom ..simulation import simulate  # noqa\n",
      ("test_errors.py::test_help_and_params_start_without_the_numerical_stack",),
      "every command pays two seconds of Numba, xarray and matplotlib before --help"),
    M("cli-flags-untranslated", "cli/common.py",
      "        flag = flags.get(name)\n", "        flag = None\n",
      ("test_errors.py::test_the_command_line_shows_its_own_flags",
       "test_errors.py::test_a_command_line_error_names_the_flag"),
      "the command line tells its user to type Python arguments"),
    M("python-error-names-flag", "simulation.py", '"give the end time in s, e.g. t_end=20"',
      '"give the end time in s, e.g. --t-end 20"',
      ("test_errors.py::test_python_errors_name_the_python_argument",
       "test_errors.py::test_library_messages_name_python_arguments_not_flags"),
      "a Python caller is told to type a command-line flag"),

    M("title-ignores-config", "params.py",
      "    if gear_keys and cfg and all(k in from_cfg for k in gear_keys):",
      "    if False:",
      ("test_plot.py::test_every_figure_and_table_names_the_model_that_ran",),
      "a fitted gear from a config file is titled as the preset's gear"),
    M("time-history-all-periods", "plot.py", "WINDOW_PERIODS = 6  #", "WINDOW_PERIODS = 0  #",
      ("test_plot.py::test_a_long_run_shows_its_last_periods_and_any_window",),
      "a 50-period run is drawn as one grey band"),
    M("plot-refuses-csv", "cli/plot.py", 'if "t" in ds.dims and "X1" in ds and "Y" in ds:',
      'if "t" in ds.dims and "X1" in ds and "q" in ds:',
      ("test_plot.py::test_a_long_run_shows_its_last_periods_and_any_window",),
      "plot refuses a run saved as CSV"),
    M("orbit-x1-in-metres", "plot.py", '    if unit == "m":\n        return var.values * 1e3, "mm"',
      '    if unit == "metre":\n        return var.values * 1e3, "mm"',
      ("test_plot.py::test_displacements_are_in_mm_in_every_figure",
       "test_plot.py::test_a_stacked_diagram_has_units_a_title_and_a_label_band"),
      "X1 in m in orbit diagrams, in mm everywhere else"),
    M("stack-raw-ticks", "plot.py",
      '    ax.yaxis.set_major_formatter(EngFormatter(unit="", places=0, sep=""))', "    pass",
      ("test_plot.py::test_a_stacked_diagram_has_units_a_title_and_a_label_band",),
      "the stacked diagram's axis reads 400000"),

    M("progress-silent-in-logs", "cli/progress.py",
      "        elif time.monotonic() - self.last >= self.every or done >= self.total:",
      "        elif False:",
      ("test_progress.py::test_a_log_gets_periodic_lines_with_the_time_left",
       "test_progress.py::test_orbit_diagram_says_how_long_before_it_starts"),
      "a sweep run from a script or CI shows nothing until it ends"),
    M("eta-without-estimate", "cli/progress.py", "    return estimate\n", "    return None\n",
      ("test_progress.py::test_durations_and_time_left_read_as_a_person_says_them",
       "test_progress.py::test_a_log_gets_periodic_lines_with_the_time_left"),
      "no time left is said before the first point is done"),
    M("estimate-ignores-threads", "analysis/orbit.py",
      "    lanes = min(threads, len(values))", "    lanes = 1",
      ("test_progress.py::test_the_estimate_scales_with_the_work",),
      "the estimate counts the points as if they ran one after another"),
    M("sweep-default-step-not-refined", "analysis/orbit.py",
      "    if steps_per_period is None and not interrupted:", "    if False:",
      ("test_orbit.py::test_a_point_that_goes_deeper_than_the_step_assumes_is_flagged",),
      "a sweep at its default step warns that the step is unstable"),

    M("describe-without-units", "params.py",
      '    items = [f"{k} = {_short(value(k))}" + (f" {unit[k]}" if unit[k] not in ("", "1") else "")',
      '    items = [f"{k} = {_short(value(k))}"',
      ("test_api.py::test_the_examples_that_run_are_true",
       "test_plot.py::test_every_figure_and_table_names_the_model_that_ran"),
      "a title says Cc = 2000 without its unit"),

    M("fit-default-eq8", "analysis/fit.py", 'def fit_gear(data, model: str = "envelope",',
      'def fit_gear(data, model: str = "eq8",',
      ("test_fit.py::test_the_default_model_fits_the_example_to_its_noise_without_a_warning",),
      "fit_gear defaults to eq8 again: residuals to 1.2 MN on the shipped example"),
    M("fit-cli-default-eq8", "cli/gears.py", 'model: str = typer.Option("envelope", "--model",',
      'model: str = typer.Option("eq8", "--model",',
      ("test_fit.py::test_fit_gear_command_writes_a_preset_the_other_commands_accept",),
      "fit-gear defaults to eq8 again, which fits the shipped example badly"),
    M("fit-noise-scale", "analysis/fit.py", "/ math.sqrt(6.0))", "/ math.sqrt(2.0))",
      ("test_fit.py::test_the_default_model_fits_the_example_to_its_noise_without_a_warning",),
      "the noise from second differences scaled as if first: 1.7 times high, poor fits pass"),
    M("fit-rms-rule-off", "analysis/fit.py", "    if q.rms > RMS_FACTOR * scale:",
      "    if q.rms > 10 * RMS_FACTOR * scale:",
      ("test_fit.py::test_eq8_on_the_example_warns_that_the_fit_is_poor",),
      "a residual rms 3.9 times the record's noise is not called poor"),
    M("fit-max-rule-off", "analysis/fit.py", "    if q.max_residual > MAX_FACTOR * scale:",
      "    if q.max_residual > 10 * MAX_FACTOR * scale:",
      ("test_fit.py::test_eq8_on_the_example_warns_that_the_fit_is_poor",),
      "a residual of 1.16 MN, 53 times the noise, is not called poor"),
    M("fit-no-warning", "analysis/fit.py",
      "        warnings.warn(quality.message(model), FitWarning, stacklevel=2)", "        pass",
      ("test_fit.py::test_eq8_on_the_example_warns_that_the_fit_is_poor",
       "test_fit.py::test_a_fit_the_record_cannot_determine_is_reported_as_failed"),
      "a poor or failed fit returns without a word"),
    M("fit-rank-exact-zeros-only", "analysis/fit.py", "    null = ~(sv > RCOND * sv[0])",
      "    null = ~(sv > 0.0 * sv[0])",
      ("test_fit.py::test_a_fit_the_record_cannot_determine_is_reported_as_failed",),
      "only an exact zero singular value is undetermined: eq8 on a 2 mm loop passes"),
    M("fit-undetermined-sigma-finite", "analysis/fit.py", "    sigma = np.where(loose, np.inf,",
      "    sigma = np.where(False, np.inf,",
      ("test_fit.py::test_a_fit_the_record_cannot_determine_is_reported_as_failed",),
      "a parameter the record does not determine gets a finite sigma"),
    M("fit-noise-record-accepted", "analysis/fit.py",
      "if math.isfinite(noise) and Fpeak < SIGNAL_FACTOR * noise:",
      "if math.isfinite(noise) and Fpeak < noise:",
      ("test_fit.py::test_a_fit_the_record_cannot_determine_is_reported_as_failed",),
      "a record of pure noise is fitted as if it were a gear"),
    M("fit-convergence-ignored", "analysis/fit.py", "status > 0, list(undetermined))",
      "True, list(undetermined))",
      ("test_fit.py::test_an_optimiser_that_does_not_converge_is_reported_as_failed",),
      "an optimiser stopped at its evaluation limit counts as converged"),
    M("fit-cli-exit-0", "cli/gears.py", "        raise typer.Exit(1)", "        raise typer.Exit(0)",
      ("test_fit.py::test_fit_gear_command_says_a_poor_or_failed_fit_in_one_line_and_exits_1",),
      "fit-gear says the fit is poor but exits 0: a script goes on with it"),
    M("fit-cli-poor-preset", "cli/gears.py", "    if q.ok:  # a failed or poor fit writes no preset",
      "    if True:  # a failed or poor fit writes no preset",
      ("test_fit.py::test_fit_gear_command_says_a_poor_or_failed_fit_in_one_line_and_exits_1",),
      "a poor fit writes a preset the other commands would run"),
    M("fit-error-cli-name", "analysis/fit.py", 'raise ParameterError("loss",',
      'raise ParameterError("--loss",',
      ("test_fit.py::test_bad_records_get_clear_errors",),
      "the library names a command-line flag to a Python caller"),
    # --- the examples: the tour notebook and the run files (issue 12) -------------------
    M("plot-closes-inline-figures", "plot.py",
      "        fig.savefig(path, dpi=dpi)\n        plt.close(fig)\n    return fig",
      "        fig.savefig(path, dpi=dpi)\n    plt.close(fig)\n    return fig",
      ("test_examples.py::test_the_tour_notebook_runs",),
      "a figure drawn without a path is closed at once: a notebook never shows it"),
    M("api-without-read-record", "__init__.py",
      '"fit_gear": ("analysis.fit", "fit_gear"), "read_record": ("analysis.fit", "read_record"),',
      '"fit_gear": ("analysis.fit", "fit_gear"),',
      ("test_examples.py::test_the_tour_notebook_runs",),
      "hh.read_record, which the tour uses, is gone from the top-level API"),
    M("from-config-drops-the-file", "params.py",
      '    merged = {**cfg["params"], **values}', "    merged = dict(values)",
      ("test_examples.py::test_an_example_run_file_says_what_it_is_for_and_loads",),
      "from_config reads a run file's preset but none of its [params]"),
    M("cli-config-values-ignored", "cli/common.py",
      '    values = dict(cfg["params"])', "    values = {}",
      ("test_examples.py::test_an_example_run_file_runs_the_commands_it_names",),
      "--config takes the file's preset and [run] but not its [params]: mt2_gear.toml "
      "runs the printed gear"),

    M("first-compile-silent", "integrate/_cache.py",
      '    return not any(_cache_folder(path).glob(f"{path.stem}.*.nbi"))', "    return False",
      ("test_cache.py::test_a_first_run_says_that_it_compiles",),
      "the first run after installing sits silent while Numba compiles"),

    M("lane-stores-dropped", "models/lanemath.py",
      'ir_utils.alias_func_extensions[("Lane", __name__)] = _lane_aliases',
      "_lane_aliases = None",
      ("test_lanes.py::test_envelope_gear_lanes_equal_the_scalar_path",),
      "Numba's dead-code elimination drops the envelope gear's commit through a Lane: the "
      "lanes run the gear with its initial force state"),
    M("lane-element-0-clobbered", "integrate/lanes.py",
      'f"        ustart = {ustart}",', 'f"        ustart = {ustart}; u0 = ustart",',
      ("test_lanes.py::test_envelope_gear_lanes_equal_the_scalar_path",),
      "on plain RK4 the contact's start elongation overwrites element 0's end elongation "
      "before its commit"),

    # periodic orbits: the monodromy across events, shooting (tests/test_periodic.py)
    M("saltation-off", "integrate/variational.py",
      "            V[i, c] += (tw.fp[i] - tw.fm[i]) * fac", "            V[i, c] += 0.0 * fac",
      ("test_periodic.py::test_monodromy_equals_finite_differences_across_impacts",),
      "the tangent crosses impacts and branch switches without the saltation matrix"),
    M("dask-basin-starts-dropped", "sweep/dask.py",
      "        starts = y0[idx] if y0.ndim == 2 else np.repeat(y0[None], len(idx), 0)",
      "        starts = np.repeat(y0[:1] if y0.ndim == 2 else y0[None], len(idx), 0)",
      ("test_dask.py::test_basins_on_a_dask_cluster_equal_the_local_run",),
      "on a Dask cluster every start of a basin grid runs from the first one"),
    M("saltation-jump-reversed", "integrate/variational.py",
      "            V[i, c] += (tw.fp[i] - tw.fm[i]) * fac",
      "            V[i, c] += (tw.fm[i] - tw.fp[i]) * fac",
      ("test_periodic.py::test_impact_oscillator_orbit_and_multipliers_against_matched_closed_form_pieces",),
      "the saltation matrix takes the field's jump with the wrong sign: the impact "
      "oscillator's multipliers no longer match the closed-form pieces"),
    M("multiplier-without-damping", "integrate/variational.py",
      "            df = d[0] * du + d[1] * dw\n", "            df = d[0] * du\n",
      ("test_periodic.py::test_the_paper_presets_multipliers_by_shooting_match_finite_differences",),
      "the tangent leaves the elements' rate derivatives out: the paper preset's multiplier "
      "by shooting is wrong"),
    M("tangent-stage-weights", "integrate/variational.py",
      "            V[i, c] += h6 * (tw.K1[i, c] + 2.0 * (tw.K2[i, c] + tw.K3[i, c]) + tw.K4[i, c])",
      "            V[i, c] += h6 * (tw.K1[i, c] + 2.0 * (tw.K2[i, c] + tw.K2[i, c]) + tw.K4[i, c])",
      ("test_periodic.py::test_linear_oscillator_monodromy_is_the_matrix_exponential",),
      "the variational equations take the wrong RK4 stage"),
    M("tangent-element-state-ignored", "integrate/variational.py",
      "                    df += d[2 + i] * V[m + so + i, c]", "                    df += 0.0",
      ("test_periodic.py::test_monodromy_equals_finite_differences_across_impacts",),
      "the envelope gear's force state does not enter the tangent within a step"),
    M("tangent-commit-elongation", "integrate/variational.py",
      "            V[m + so + ES_U, c] = du", "            V[m + so + ES_U, c] = 0.0",
      ("test_periodic.py::test_monodromy_equals_finite_differences_across_impacts",),
      "the envelope gear's committed elongation loses its derivative"),
    M("shooting-settles-at-phase-0", "analysis/periodic.py",
      "        fl = self.run(z, transient + self.npre / self.nper, tangent=False, step0=0)[0]",
      "        fl = self.run(z, transient, tangent=False, step0=0)[0]",
      ("test_periodic.py::test_monodromy_equals_finite_differences_across_impacts",),
      "the guess is taken at phase 0 whatever the strobe phase"),
    M("newton-wrong-way", "analysis/periodic.py",
      "            dz = -np.linalg.solve(A, r * scale)", "            dz = np.linalg.solve(A, r * scale)",
      ("test_periodic.py::test_shooting_finds_the_unstable_1p_orbit_past_the_first_doubling",),
      "Newton steps away from the orbit"),
    M("least-period-never", "analysis/periodic.py",
      "            return k\n    return n", "            return n\n    return n",
      ("test_periodic.py::test_a_2p_search_on_a_1p_orbit_says_so",),
      "a 2P search that lands on a 1P orbit calls it 2P"),

    # --- dp5 in orbit_diagram -----------------------------------------------------------
    M("dp5-check-same-rtol", "analysis/orbit.py",
      '                          **{**kw, "rtol": kw["rtol"] / 2})', "                          **kw)",
      ("test_dp5.py::test_dp5_check_step_reruns_at_half_the_tolerance",),
      "dp5's check_step reruns at the same tolerance: no label can ever change"),
    M("dp5-rtol-dropped", "analysis/orbit.py",
      "              device=device, rtol=float(rtol) if dp else None)",
      "              device=device, rtol=1e-7 if dp else None)",
      ("test_dp5.py::test_orbit_diagram_dp5_is_orbit_sweep",),
      "orbit_diagram's rtol never reaches dp5: every sweep runs at the default"),
    M("dp5-envelope-taken", "analysis/orbit.py",
      "    dp5.refuse_state(model.chain.pack())", "    pass",
      ("test_dp5.py::test_dp5_refuses_up_front_what_it_does_not_integrate",),
      "dp5 runs the envelope gear, whose hysteresis then depends on the adaptive step"),
    M("dp5-resume-any-rtol", "sweep/resume.py",
      '        ("rtol", a.get("rtol"), rtol, _same_float(a.get("rtol"), rtol)),',
      '        ("rtol", a.get("rtol"), rtol, True),',
      ("test_dp5.py::test_dp5_continue_seed_resume_and_status",),
      "resume mixes points computed at another dp5 tolerance into the sweep"),

    # continuation (tests/test_continuation.py)
    M("pd-test-at-plus-one", "analysis/continuation.py",
      "        pd = float(np.prod(mu + 1.0).real)", "        pd = float(np.prod(mu - 1.0).real)",
      ("test_continuation.py::test_duffing_cascade_ratios_approach_feigenbaum",),
      "the period-doubling test function watches +1: doublings are missed"),
    M("grazing-unseen", "analysis/continuation.py",
      "        if self._grazed(a, b):", "        if False:",
      ("test_continuation.py::test_grazing_where_the_amplitude_reaches_the_gap",),
      "a change of the events per orbit is not located as a grazing"),
    M("branch-heads-backwards", "analysis/continuation.py",
      "        guess[q] = self.direction", "        guess[q] = -self.direction",
      ("test_continuation.py::test_a_linear_branch_has_no_bifurcation_and_its_multipliers_in_closed_form",),
      "the branch sets off away from stop"),
    M("switch-without-kick", "analysis/continuation.py",
      "            for amp in (1e-3, 1e-2, 3e-2):", "            for amp in (0.0,):",
      ("test_continuation.py::test_duffing_cascade_ratios_approach_feigenbaum",),
      "the doubled orbit is sought from the critical point itself: Newton returns the 1P"),

    # basins and the spectrum (tests/test_basins.py, tests/test_periodic.py)
    M("basins-resume-recomputes", "analysis/basins.py",
      "        if rows_done[j]:\n            continue", "        if False:\n            continue",
      ("test_basins.py::test_an_interrupted_grid_resumes_to_the_same_basins",),
      "a resumed grid recomputes the rows it already has"),
    M("basins-cycles-never-match", "analysis/basins.py",
      "                if per > 0 and _same_cycle(pts[-per:], f[\"points\"], match * size):",
      "                if per > 0 and _same_cycle(pts[-per:], f[\"points\"], 0.0):",
      ("test_basins.py::test_the_double_well_has_two_1p_attractors_one_in_each_well",),
      "every start is an attractor of its own"),
    M("spectrum-half-stretch", "analysis/lyapunov.py",
      "        sums += np.log(np.abs(d))", "        sums += 0.5 * np.log(np.abs(d))",
      ("test_periodic.py::test_spectrum_of_a_linear_oscillator_and_liouville",),
      "the exponents count half of each period's stretch"),
    M("divergence-misses-damping", "integrate/variational.py",
      "            tr[0] -= d[1] * ch.minv[a]", "            tr[0] -= 0.0",
      ("test_periodic.py::test_spectrum_across_impacts_obeys_liouville_with_the_saltation_determinants",),
      "the phase-volume check leaves the damping of an element's first node out"),

    # regime maps (tests/test_regime.py)
    M("regime-row-at-base-y", "analysis/regime.py",
      "        at = model.at(y, float(ys[j]))", "        at = model",
      ("test_regime.py::test_every_cell_is_the_orbit_diagram_of_its_row",),
      "every row of the map runs at the model's own y, not the row's"),
    M("regime-resume-recomputes", "analysis/regime.py",
      "        if rows[j] is not None:\n            continue", "        if False:\n            continue",
      ("test_regime.py::test_an_interrupted_map_resumes_to_the_same_result",),
      "a resumed map recomputes the rows it already has"),
    M("regime-interrupted-row-kept", "analysis/regime.py",
      "        if not od.attrs[\"complete\"]:  # Ctrl-C inside the row: the map ends before it\n            break",
      "        if False:\n            break",
      ("test_regime.py::test_ctrl_c_inside_a_row_ends_the_map_before_that_row",),
      "a row stopped by Ctrl-C is kept as done, its missing points with it"),
    M("report-partial-run-kept", "report/runs.py",
      "    if not ds.attrs.get(\"complete\", 1):  # a sweep stopped by Ctrl-C returns what it has",
      "    if False:  # a sweep stopped by Ctrl-C returns what it has",
      ("test_report.py::test_an_interrupted_reproduce_keeps_its_finished_runs_and_points",),
      "a sweep stopped by Ctrl-C is kept as a finished run"),
    M("report-trend-any-rise", "report/items.py",
      "    verdict = (\"reproduced\" if (steps >= 0).all() and (steps > 0).any() else",
      "    verdict = (\"reproduced\" if (steps > 0).any() else",
      ("test_report.py::test_a_trend_counts_only_converged_chaos_and_must_hold_row_after_row",),
      "a trend counts as reproduced where the share rises once and falls elsewhere"),
    M("regime-peak-from-x0", "analysis/regime.py",
      "                    x0=od[\"state_end\"].values[i], s0=s0, throw=False, **kw)",
      "                    x0=None, s0=s0, throw=False, **kw)",
      ("test_regime.py::test_peak_force_is_that_of_the_trajectory_going_on",),
      "the peak force is taken from a run that starts again at x0, not where the point ended"),
    M("simulate-s0-ignored", "simulation.py",
      "    s = pk.state0() if s0 is None else s0.copy()", "    s = pk.state0()",
      ("test_simulation.py::test_a_run_from_an_orbit_points_end_state_goes_on",),
      "a run given the envelope gear's state starts it again from zero force"),

    # the report (tests/test_report.py)
    M("report-halving-any-fall", "report/items.py",
      "                            and (seq[-1][1] // n) & (seq[-1][1] // n - 1) == 0):",
      "                            ):",
      ("test_report.py::test_an_inverse_doubling_is_chaos_then_periods_halving_in_the_sweep_order",),
      "a fall from 3P to 1P counts as a period halving"),
    M("report-halving-ignores-direction", "report/items.py",
      "    j = j[::-1] if direction == \"down\" else j",
      "    j = j",
      ("test_report.py::test_an_inverse_doubling_is_chaos_then_periods_halving_in_the_sweep_order",),
      "a sweep down in the parameter is read upwards"),
    M("report-locking-unconverged", "report/items.py",
      "          if ok[i] and ok[i + 1] and lab[i] == \"quasi-periodic\" and _period(lab[i + 1])]",
      "          if lab[i] == \"quasi-periodic\" and _period(lab[i + 1])]",
      ("test_report.py::test_phase_locking_is_quasi_periodic_motion_next_to_a_periodic_orbit",),
      "a locked orbit whose label changes at half the step counts"),
    M("cli-orbit-x0-ignored", "cli/orbit.py",
      "    kw = dict(transient=transient, record=record, seed=seed, direction=direction, x0=x0v,",
      "    kw = dict(transient=transient, record=record, seed=seed, direction=direction, x0=None,",
      ("test_cli.py::test_orbit_diagram_cli_starts_from_x0",),
      "orbit-diagram runs from the preset's state whatever --x0 says"),
    M("report-unconverged-counted", "report/items.py",
      "    return ~ds[\"label_changed\"].values.astype(bool)",
      "    return np.ones(ds[\"label\"].shape, dtype=bool)",
      ("test_report.py::test_a_label_that_changes_at_half_the_step_counts_as_not_converged",),
      "a label that changes at half the step counts as found"),
    M("report-key-ignores-options", "report/runs.py",
      "        text = json.dumps([self.kind, self.preset, self.params, _plain(self.options),",
      "        text = json.dumps([self.kind, self.preset, self.params, None,",
      ("test_report.py::test_a_run_is_keyed_by_its_inputs",),
      "a run with other options is loaded from the cache of the old ones"),
    M("report-cache-never-read", "report/runs.py",
      "    if path.exists():\n        ds = load(path)\n        if ds.attrs.get(\"complete\", 1):",
      "    if False:\n        ds = load(path)\n        if ds.attrs.get(\"complete\", 1):",
      ("test_report.py::test_a_second_reproduce_loads_every_run_from_the_cache",),
      "a second reproduce recomputes every run"),
    M("report-axes-before-layout", "report/__init__.py",
      'fig.savefig(self.out / "img" / name, dpi=110)  # lays the figure out, then draws it',
      'fig.savefig(self.out / "img" / name, dpi=110); fig.canvas.draw()',
      ("test_report.py::test_each_explorer_knows_where_its_axes_lie_in_the_saved_image",),
      "the axes' place read after a second layout, not the saved image's: clicks miss"),
    M("report-click-y-flipped", "report/write.py",
      "  var y=Y[0]+(a.bottom-fy)/(a.bottom-a.top)*(Y[1]-Y[0]);",
      "  var y=Y[0]+(fy-a.top)/(a.bottom-a.top)*(Y[1]-Y[0]);",
      ("test_report.py::test_the_report_in_a_headless_browser",),
      "a click on a regime map shows the point mirrored in y"),
    M("estimate-never-remembers", "analysis/orbit.py",
      "    old = None if recalibrate else _rates().get(key)", "    old = None",
      ("test_progress.py::test_a_calibration_is_remembered_and_reused_without_running",),
      "every estimate runs its calibration again, also for the same sweep"),
    M("estimate-key-ignores-integrator", "analysis/orbit.py",
      "    key = _rate_key(pk, param, integrator, on_lanes,",
      "    key = _rate_key(pk, param, on_lanes,",
      ("test_progress.py::test_a_calibration_is_remembered_and_reused_without_running",),
      "an rk4 sweep's estimate reuses the rk4_event calibration"),
    M("estimate-remembered-step-ignored", "analysis/orbit.py",
      "        steps = np.array([_period(model, param, float(x)) for x in values]) / old[\"h\"]",
      "        steps = np.array([_period(model, param, v) for x in values]) / old[\"h\"]",
      ("test_progress.py::test_a_calibration_is_remembered_and_reused_without_running",),
      "a remembered calibration gives every point the middle point's steps"),
    M("simd-not-asked", "__init__.py",
      "prefer_wide_vectors()  # before any @njit of the process (see heavyhaul._simd)",
      "pass  # before any @njit of the process (see heavyhaul._simd)",
      ("test_simd.py::test_a_process_that_imports_heavyhaul_compiles_with_them",
       "test_simd.py::test_importing_heavyhaul_asks_for_them"),
      "the lane kernels compile 4 doubles wide on a CPU that takes 8"),
    M("simd-user-features-overwritten", "_simd.py",
      "    if have is not None:\n        return have.endswith(\",\" + TUNING)",
      "    if False:\n        return have.endswith(\",\" + TUNING)",
      ("test_simd.py::test_the_users_choice_stands",),
      "the user's NUMBA_CPU_FEATURES is replaced by the host's"),
    M("powexp-sum-rounded", "models/lanemath.py",
      "    sl = (yh - (sh - bb)) + (y - bb)  # sh + sl = yh + y exactly",
      "    sl = 0.0  # sh + sl = yh + y exactly",
      ("test_lanemath.py::test_power_times_exponential_within_a_few_ulp",),
      "the lanes' rate term loses the rounding of log-power plus rate exponent"),
    M("lanes-rate-factor-dropped", "models/lanemath.py",
      "            a = vpowexp(abs(x), e, y)",
      "            a = vpowexp(abs(x), e, 0.0)",
      ("test_lanemath.py::test_the_gear_law_on_a_lane_is_the_scalar_law_within_a_few_ulp",),
      "the lanes' gear force loses its rate factor e^(-g3 |V/vmax|^r)"),
    M("lanes-lane-rate-exponential-skipped", "models/lanemath.py",
      "            return 1.0 if g == 0.0 else vexp(g * s)",
      "            return 1.0",
      ("test_lanemath.py::test_the_gear_law_on_a_lane_is_the_scalar_law_within_a_few_ulp",),
      "the lanes' gear loses its exponential stiffening e^(g1 s)"),
    M("sharp-coefficient-crossed", "models/elements.py",
      "    f4 = p[ql + B_F4] if c else p[qu + B_F4]",
      "    f4 = p[qu + B_F4]",
      ("test_elements.py::test_eq8_sharp_table1",),
      "the sharp switch's loading branch takes the unloading F4"),
    M("lanes-scalar-rate-exponential-skipped", "models/lanemath.py",
      "    def scalar(p, g, s):\n        return math.exp(g * s)",
      "    def scalar(p, g, s):\n        return 1.0",
      ("test_gears.py", "test_kernels.py"),
      "the scalar gear's exponential stiffening e^(g1 s) is taken as 1"),
    M("lanes-zero-rate-for-all", "integrate/lanes.py",
      "            + tuple((i, 0.0) for i in zeros if row[i] == 0.0))",
      "            + tuple((i, 0.0) for i in zeros))",
      ("test_lanes.py::test_a_zero_rate_is_compiled_out_only_where_every_point_of_the_block_has_it",),
      "a lane kernel takes every gear rate as zero, nonzero ones too"),
    M("numba-notes-shown", "errors.py",
      "        warnings.filterwarnings(\"ignore\", category=NumbaIRAssumptionWarning)",
      "        pass",
      ("test_errors.py::test_numbas_notes_on_its_own_ir_stay_out_of_recorded_warnings",),
      "Numba's notes on its own IR are shown with the run's warnings"),
    M("recorded-warnings-once", "errors.py",
      "        warnings.simplefilter(\"always\")",
      "        warnings.simplefilter(\"default\")",
      ("test_errors.py::test_numbas_notes_on_its_own_ir_stay_out_of_recorded_warnings",),
      "a run's repeated warning is recorded once, not each time"),
    M("simd-fake-host-leaks", "_simd.py",
      "    environ = os.environ if real else environ",
      "    environ = os.environ",
      ("test_simd.py::test_wide_vectors_are_asked_for_only_where_the_cpu_has_them",
       "test_simd.py::test_a_fake_host_never_reaches_the_process_environment"),
      "a test's fake AVX-512 host writes the process environment its children inherit"),
    M("simd-without-avx512", "_simd.py",
      "    if not features.get(\"avx512f\", False):", "    if False:",
      ("test_simd.py::test_wide_vectors_are_asked_for_only_where_the_cpu_has_them",),
      "512-bit vectors are asked for on a CPU without AVX-512"),
    M("lanes-never-run", "sweep/local.py",
      '    if kernel == "lanes" and lanes.usable(ref, job["method"]):',
      "    if False:",
      ("test_lanes.py::test_lanes_ran",),
      "a sweep asked for the lanes runs every point on the scalar path"),
    M("stroke-check-silent", "simulation.py",
      "    if rate * dt > RK4_STABILITY and status == \"ok\":  # a divergence is reported already",
      "    if False:",
      ("test_simulation.py::test_run_checks_the_reached_stroke_against_the_step",),
      "a run whose gears go deeper than its step allows says nothing"),
    M("laws-inlined-again", "integrate/laws.py",
      "    return njit(**FLAGS)(law.py_func)",
      "    return law",
      ("test_laws.py::test_the_kernels_call_the_laws_compiled_once_not_copies_of_them",),
      "the core kernels copy every law into every call site again (compile time)"),
    M("accelerator-inlines-laws", "integrate/codegen.py",
      '"from heavyhaul.integrate.laws import " + ", ".join(laws.ONE_PASS),',
      '"from heavyhaul.models.elements import " + ", ".join(laws.ONE_PASS),',
      ("test_laws.py::test_the_kernels_call_the_laws_compiled_once_not_copies_of_them",),
      "every generated accelerator copies the laws again (compile time)"),
    M("lanes-inline-dispatchers", "integrate/lanes.py",
      "        return el.law_call(name, kind, **args)",
      '        return f"{name}({kind}, " + ", ".join(args.values()) + ")"',
      ("test_laws.py::test_the_lane_kernels_inline_each_kinds_own_law_not_the_dispatcher",),
      "the lane kernels inline the dispatchers again, every kind's law at each call (compile "
      "time)"),
    M("lanes-method-ignored", "integrate/lanes.py",
      "        module(pk, dict(key), op.method).sweep(",
      "        module(pk, dict(key)).sweep(",
      ("test_lanes.py::test_periodic_points_agree",),
      "an rk4_event lane sweep runs the plain RK4 module's vector step"),
    M("lanes-both-steps", "integrate/lanes.py",
      '    steps = [*rhs(event), *vector_step(event), vstep, "", ""]',
      '    steps = [*rhs(False), *rhs(True), *vector_step(False), *vector_step(True), vstep, "", ""]',
      ("test_laws.py::test_a_lane_module_holds_the_vector_step_of_its_method_alone",),
      "every lane module compiles both methods' vector steps again (compile time)"),
    M("warm-never-awaited", "report/__init__.py",
      "                await_warm(warm)",
      "                pass",
      ("test_report.py::test_reproduce_waits_for_the_warmed_kernels_before_its_first_sweep",),
      "the first sweep compiles its kernels while the warming process still compiles them"),
    M("warm-left-running", "report/__init__.py",
      "            warm.kill()",
      "            pass",
      ("test_report.py::test_reproduce_waits_for_the_warmed_kernels_before_its_first_sweep",),
      "a reproduce that fails leaves the warming process running"),
    M("warm-with-nothing-beside", "report/runs.py",
      '    if (first is None or not any(r.kind == "impact" for r in todo[:first])',
      '    if (first is None',
      ("test_report.py::test_the_sweep_kernels_compile_beside_the_impact_test_where_that_saves_time",),
      "the warming process starts where the sweep would wait for it at once"),
    M("warm-a-warm-cache", "report/runs.py",
      "            or (os.cpu_count() or 1) < 2 or not cold(sections.__file__)):",
      "            or (os.cpu_count() or 1) < 2):",
      ("test_report.py::test_the_sweep_kernels_compile_beside_the_impact_test_where_that_saves_time",),
      "the warming process starts where the sweep kernels are cached already"),
    M("law-call-keeps-names", "models/elements.py",
      '    names = {**args, "kind": str(kind)}',
      '    names = {"kind": str(kind)}',
      ("test_laws.py::test_a_kinds_own_call_renames_its_arguments_and_takes_the_protocols_default",),
      "a kind's own call keeps the dispatcher's argument names instead of the caller's"),
    M("twins-reassociate", "integrate/laws.py",
      'FLAGS = dict(cache=True, error_model="numpy", fastmath={"contract"})',
      'FLAGS = dict(cache=True, error_model="numpy", fastmath=True)',
      ("test_laws.py::test_a_twin_is_its_law_bit_for_bit",),
      "the twins are compiled with other flags than the kernels: other bits"),
    M("check-beside-unused", "analysis/orbit.py",
      "                    if beside is not None else None)",
      "                    if False else None)",
      ("test_beside.py::test_the_check_beside_gives_the_numbers_of_the_check_after",),
      "a continued sweep's half-step check runs after it again, not beside it"),
    M("beside-any-key", "sweep/beside.py",
      "        if key != self.key:",
      "        if False:",
      ("test_beside.py::test_a_pass_beside_hands_over_only_what_it_was_started_for",),
      "a check started for other steps (the first pass refined one) is taken"),
    M("beside-warnings-lost", "sweep/beside.py",
      "            warnings.warn(message, category, stacklevel=3)",
      "            pass",
      ("test_beside.py::test_the_check_beside_gives_the_numbers_of_the_check_after",),
      "the check's warnings (a coarse step) are lost in the other process"),
    M("beside-progress-lost", "sweep/beside.py",
      "                    progress(msg[1], msg[2])",
      "                    pass",
      ("test_beside.py",),
      "the progress bar stops while the check runs beside the sweep"),
    M("beside-plans-on-bad-input", "analysis/orbit.py",
      "    except (ParameterError, ValueError, TypeError):\n        return None  # the first pass",
      "    except ParameterError:\n        return None  # the first pass",
      ("test_beside.py::test_bad_input_to_a_checked_continued_sweep_is_refused_by_name",),
      "a bad transient reaches a traceback from the check's planning, not the named error"),
    M("estimate-ignores-beside", "analysis/orbit.py",
      "    work *= (2 if beside else 3) if check_step else 1",
      "    work *= 3 if check_step else 1",
      ("test_progress.py::test_the_estimate_counts_the_check_beside_a_continued_sweep",),
      "the estimate counts a check that runs beside the sweep as if it ran after it"),
    M("beside-from-a-daemon", "analysis/orbit.py",
      "            or multiprocessing.current_process().daemon):",
      "            or False):",
      ("test_beside.py::test_a_pool_worker_runs_the_check_after_the_sweep",),
      "a checked continued sweep in a pool's worker fails to start its check's process"),

]


def _copy_tree(dst: Path) -> None:
    for name in ("src", "tests", "examples"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns(
            "__pycache__", "*.pyc", ".hypothesis"))
    for name in ("README.md", "pyproject.toml"):
        shutil.copy2(ROOT / name, dst / name)
    (dst / "docs").mkdir()
    for f in (ROOT / "docs").glob("*.md"):
        shutil.copy2(f, dst / "docs" / f.name)


def _env(work: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(work / "src"),
           "HEAVYHAUL_CACHE_DIR": str(work / "kernel-cache"), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)  # caches beside the copy's sources, where _cache guards them
    return env


def _pytest(work: Path, tests) -> tuple[bool, float, str]:
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "-m", "slow or not slow", *[f"tests/{t}" for t in tests]]
    r = subprocess.run(cmd, cwd=work, env=_env(work), capture_output=True, text=True)
    return r.returncode == 0, time.perf_counter() - t0, (r.stdout + r.stderr)[-2000:]


def _try(master: Path, slot: Path, m: Mutation) -> tuple[bool, float, str]:
    """Run ``m`` in ``slot``: a fresh copy of the warmed ``master`` (its Numba caches
    copied with their time stamps, so only what the mutation touches recompiles)."""
    shutil.rmtree(slot, ignore_errors=True)
    shutil.copytree(master, slot, symlinks=True)
    f = slot / "src" / "heavyhaul" / m.path
    f.write_text(f.read_text().replace(m.old, m.new))
    return _pytest(slot, m.tests)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--only", nargs="*", help="run only these mutations")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="mutations run at once [default: the cores]")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copies")
    args = ap.parse_args(argv)
    todo = [m for m in MUTATIONS if not args.only or m.name in args.only]
    if args.list:
        for m in todo:
            print(f"{m.name:24s} {m.path}: {m.why}")
        return 0
    root = Path(tempfile.mkdtemp(prefix="heavyhaul-mutate-"))
    master = root / "master"
    _copy_tree(master)
    pkg = master / "src" / "heavyhaul"
    for m in todo:  # every mutation must apply to the source as it is
        text = (pkg / m.path).read_text()
        if text.count(m.old) != 1:
            print(f"mutation {m.name}: its line occurs {text.count(m.old)} times in {m.path}; "
                  "update tools/mutate.py", file=sys.stderr)
            return 2
    t_start = time.perf_counter()
    tests = sorted({t for m in todo for t in m.tests})
    ok, dt, log = _pytest(master, tests)  # also warms the master's caches
    print(f"unmutated copy: {'pass' if ok else 'FAIL'} ({dt:.0f} s, {len(tests)} test ids)",
          flush=True)
    if not ok:
        print(log, file=sys.stderr)
        return 1
    slots = [root / f"slot{i}" for i in range(max(1, args.jobs))]
    free = list(slots)
    lock = threading.Lock()

    def one(m):
        with lock:
            slot = free.pop()
        try:
            return m, _try(master, slot, m)
        finally:
            with lock:
                free.append(slot)

    missed = []
    with ThreadPoolExecutor(len(slots)) as pool:
        for m, (passed, dt, log) in pool.map(one, todo):
            print(f"{'caught    ' if not passed else 'NOT CAUGHT'} {m.name:24s} ({dt:4.0f} s) "
                  f"{m.why}", flush=True)
            if passed:
                missed.append(m.name)
    if args.keep:
        print(f"copies kept in {root}")
    else:
        shutil.rmtree(root, ignore_errors=True)
    print(f"{len(todo) - len(missed)} of {len(todo)} mutations caught in "
          f"{time.perf_counter() - t_start:.0f} s"
          + (f"; not caught: {', '.join(missed)}" if missed else ""))
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
