import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # so tests can import mk_ini.py from the project root


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run inside a fresh temporary folder (relative paths of scenes land there)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")
    for kind, what in KINDS.items():
        config.addinivalue_line("markers", f"{kind}: {what}")


# Every test file is of one kind (run one kind with `pytest -m physics`, say); the fast
# lane for everyday work is `pytest -m "not slow"`, and CI runs everything.
KINDS = {
    "unit": "a function against a formula, a reference sum or an invariant, in-process and quick",
    "physics": "a simulation against an analytic solution, a conservation law, a convergence rate or a "
               "known figure",
    "cli": "the program as a user meets it: the command line, its files and faults, the API, the study",
}
FILE_KINDS = {
    "unit": ["test_kernels.py", "test_neighbours.py", "test_polytrope.py", "test_sph.py", "test_properties.py",
             "test_progress.py", "test_layers.py", "test_balsara.py", "test_affine.py", "test_compile_cache.py",
             "test_cullen_dehnen.py",
             "test_docs_drift.py",
             "test_threads_by_load.py"],
    "physics": ["test_regression.py", "test_run.py", "test_breathing.py", "test_stability.py", "test_scenes.py",
                "test_self_gravity.py", "test_viscosity.py", "test_adaptive_h.py", "test_initial_profiles.py",
                "test_effect_contract.py", "test_viscosity_switch.py", "test_iad.py"],
    "cli": ["test_bad_input.py", "test_faults.py", "test_fuzz.py", "test_output_tools.py", "test_resume.py",
            "test_viscous_resume.py", "test_study.py", "test_study_faults.py", "test_input_faults.py",
            "test_api.py", "test_speed_paths.py", "test_hostile_env.py", "test_hostile_caches.py",
            "test_newcomer.py", "test_mk_ini.py", "test_docs.py", "test_hostile_cli.py", "test_xdmf.py",
            "test_view.py", "test_notebook.py", "test_phantom_peer.py"],
}
KIND_OF = {name: kind for kind, names in FILE_KINDS.items() for name in names}


def pytest_collection_modifyitems(config, items):
    for item in items:
        kind = KIND_OF.get(item.path.name)
        if kind is None:
            raise pytest.UsageError(f"tests/{item.path.name}: not in tests/conftest.py's FILE_KINDS; "
                                    f"say which kind of test it is ({', '.join(KINDS)})")
        item.add_marker(getattr(pytest.mark, kind))
        if item.originalname in SLOW.get(item.path.name, ()):
            item.add_marker(pytest.mark.slow)

# Left out of the fast lane besides the tests marked @pytest.mark.slow in their files: those
# measured over 2 s each on the development machine (and the families of cases that add up to
# more) (`pytest --durations=0`). The sheet's
# production run, the regression, the breathing mode and the fast sums stay in the lane.
SLOW = {
    "test_docs.py": {"test_the_parameter_reference_holds_every_key_of_the_schema"},
    "test_faults.py": {"test_a_folder_holding_another_run_is_refused_or_replaced_with_overwrite",
                       "test_a_read_only_install_runs_with_its_numba_cache_in_the_users_cache",
                       "test_a_home_where_no_cache_can_be_made_still_runs",
                       "test_a_signal_at_any_moment_leaves_a_folder_that_resume_completes_bit_for_bit",
                       "test_animate_draws_each_frame_once_whatever_the_frame_rate",
                       "test_no_command_follows_a_link_out_of_the_output_folder",
                       "test_no_command_removes_a_file_toystar_did_not_create",
                       "test_the_tools_refuse_a_run_that_has_not_finished_animate_unless_partial",
                       "test_resume_removes_only_the_temporary_files_toystar_wrote"},
    "test_affine.py": {"test_relaxed_start_is_nearer_sph_equilibrium_than_the_lattice"},
    "test_fuzz.py": {"test_fuzzed_particle_files"},
    "test_initial_profiles.py": {"test_lattice_starts_closer_to_the_analytic_star_than_the_relaxed_star"},
    "test_newcomer.py": {"test_changing_N_beside_a_recorded_file_stops_with_both_values",
                         "test_set_errors_are_the_files_errors",
                         "test_set_is_kept_in_the_scene_copy_and_a_resume_continues_that_run",
                         "test_threads_are_validated_used_and_recorded"},
    "test_output_tools.py": {"test_gif_shows_the_snapshots_in_time_order",
                             "test_swiftsimio_opens_the_snapshot_as_it_is", "test_yt_opens_the_snapshot_as_it_is"},
    "test_properties.py": {"test_density_is_positive_and_the_direct_sum",
                           "test_pressure_force_is_finite_and_conserves_linear_and_angular_momentum"},
    "test_resume.py": {"test_a_second_writer_is_refused_while_a_run_owns_its_folder",
                       "test_killed_run_leaves_only_complete_files_and_resumes_bit_identically",
                       "test_signal_saves_the_state_exits_130_and_resume_is_bit_identical"},
    "test_run.py": {"test_cli_run_writes_every_output"},
    "test_scenes.py": {"test_collision_conserves_mass_and_momentum_and_merges_onto_the_analytic_star",
                       "test_damped_harmonic_matches_the_damped_oscillator_to_second_order",
                       "test_every_builtin_scene_runs_from_the_cli",
                       "test_free_expansion_conserves_momentum_centre_of_mass_and_energy",
                       "test_harmonic_follows_the_oscillator_within_the_leapfrog_phase_error",
                       "test_polytrope_n15_relaxes_onto_its_own_profile",
                       "test_scene_without_pressure_does_no_density_sum_and_no_neighbour_search",
                       "test_typo_in_a_scene_is_one_line_error",
                       "test_undamped_energy_stays_bounded_with_leapfrog_and_drifts_with_euler"},
    "test_self_gravity.py": {"test_a_scene_without_self_gravity_loads_none_of_it",
                             "test_energy_is_conserved_to_second_order_without_damping"},
    "test_speed_paths.py": {"test_bench_quick_runs_and_writes_its_figures"},
    "test_study.py": {"test_an_address_with_no_scheduler_is_a_one_line_error"},
    "test_viscosity_switch.py": {"test_the_switch_keeps_the_quadrupole_that_a_constant_alpha_damps"},
    "test_study_faults.py": {"test_a_density_series_of_one_particle_is_recorded_and_drawn",
                             "test_a_users_study_toml_is_never_replaced",
                             "test_an_address_that_is_not_a_scheduler_is_one_line",
                             "test_fresh_removes_only_the_rows_the_study_recorded"},
}
