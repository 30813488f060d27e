# The two commands of the README. Both create the virtual environment and install the project first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,bags]"
	touch $(STAMP)

.PHONY: run test bench exploration-benchmark factor-calibration
run: $(STAMP)  ## explore the bundled default world and write the maps to out/default
	$(VENV)/bin/hybridmap run configs/default.toml --out out/default

test: $(STAMP)  ## lint and run the whole test suite
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -n 2 -q

bench: $(STAMP)  ## the benchmarks (some read ../shared/data when it exists)
	$(PY) benchmarks/run_all.py

EXPLORATION_CSV := docs/exploration_results.csv
# the same runs made with the previous code (session 23's, before the leg guard's tolerance), compared run
# by run where made on the same machine
EXPLORATION_PREVIOUS := docs/exploration_results_s23.csv
# the same runs of the same code made on another machine (session 14's nbv_pg and frontier): the noise floor
EXPLORATION_RERUN := docs/exploration_results_s14_houseexpo.csv
# the path to 95 % with the map known, the same plans and starts (benchmarks/known_map_bound.py, about 30 min)
KNOWN_MAP_CSV := docs/known_map_bound.csv
# the opt-in variants added since session 20 (legs stopping in view, a wider margin, corner clearance, the ALIGN heading gate)
VARIANTS_S20 := nbv_pg_legview,frontier_legview,nbv_pg_margin10,frontier_margin10,nbv_pg_clear,frontier_clear,nbv_pg_gate,frontier_gate
VARIANTS := nbv_pg_reanchor,frontier_reanchor,nbv_pg_dense,nbv_pg_approach,nbv_pg_nearstart,frontier_nearstart,nbv_pg_cont,nbv_pg_gbump,frontier_gbump,nbv_pg_anchored,nbv_pg_relink,nbv_pg_signed,nbv_pg_tour,nbv_pg_rate,nbv_pg_look,nbv_pg_oracle,nbv_pg_oracle2,$(VARIANTS_S20)
# (nbv_pg_exhaust and frontier_exhaust were measured on older code, in docs/exploration_results_s10.csv, and
# nbv_pg_mingain and _mingain_commit in _s8.csv; nbv_pg_zeta and _commit on the HouseExpo plans only; --strategies
# still runs any of them. `bench_exploration.py ... --dry-run` lists the runs a line would make)
# (the issue's four strategies, nbv, nbv_pg, frontier and nbv_no_overlap, the two before the guard's tolerance, and nbv_pg_relink, _signed, _tour, _rate, _look, both oracles, _legview, _clear and _gate also run seeds 4-6: the
# goal's figure rests on the seeds)
exploration-benchmark: $(STAMP)  ## docs/benchmarks.md: NBV vs frontier over ../shared plans (about 8 h on 2 cores from scratch; resumable)
	$(PY) benchmarks/bench_exploration.py --plans 12 --seeds 3 --max-views 300 --csv $(EXPLORATION_CSV)
	$(PY) benchmarks/bench_exploration.py --plans 12 --seeds 6 --max-views 300 --strategies nbv,nbv_pg,frontier,nbv_no_overlap,nbv_pg_gtol0,frontier_gtol0,nbv_pg_reanchor,frontier_reanchor,nbv_pg_dense,nbv_pg_approach,nbv_pg_nearstart,frontier_nearstart,nbv_pg_relink,nbv_pg_signed,nbv_pg_tour,nbv_pg_rate,nbv_pg_look,nbv_pg_oracle,nbv_pg_oracle2,nbv_pg_lam025_tol,nbv_pg_lam1_tol,\
	nbv_pg_legview,frontier_legview,nbv_pg_clear,frontier_clear,nbv_pg_gate,frontier_gate,\
	nbv_pg_spiral,frontier_spiral,nbv_spiral,nbv_no_overlap_spiral,nbv_notrack,nbv_pg_notrack,frontier_notrack,nbv_no_overlap_notrack,\
	nbv_pg_spiralguard,frontier_spiralguard,nbv_pg_relocgate,frontier_relocgate,nbv_pg_relocxy,frontier_relocxy,nbv_pg_spiralgain,nbv_spiralgain,\
	nbv_pg_linkcov1,frontier_linkcov1,nbv_pg_linkcov4,frontier_linkcov4,nbv_pg_reverse,frontier_reverse \
		--csv $(EXPLORATION_CSV)
	$(PY) benchmarks/bench_exploration.py --buildings --seeds 3 --max-views 300 \
		--strategies nbv,nbv_pg,frontier,nbv_no_overlap,nbv_pg_gtol0,frontier_gtol0,nbv_notrack,nbv_pg_notrack,frontier_notrack,nbv_no_overlap_notrack,nbv_pg_relocgate,frontier_relocgate,nbv_pg_relocxy,frontier_relocxy,nbv_pg_spiralgain,nbv_spiralgain,nbv_pg_linkcov1,frontier_linkcov1,nbv_pg_linkcov4,frontier_linkcov4,nbv_pg_reverse,frontier_reverse \
		--csv $(EXPLORATION_CSV)
	$(PY) benchmarks/bench_exploration.py --plans 12 --seeds 3 --max-views 300 \
		--strategies $(VARIANTS) --csv $(EXPLORATION_CSV)
	$(PY) benchmarks/bench_exploration.py --buildings --seeds 3 --max-views 300 \
		--strategies $(VARIANTS) --csv $(EXPLORATION_CSV)
	$(PY) benchmarks/bench_exploration.py --plans 12 --seeds 3 --max-views 300 \
		--strategies nbv_pg_lam02,nbv_pg_lam1,nbv_pg_lam3 \
		--csv $(EXPLORATION_CSV)
	$(PY) benchmarks/known_map_bound.py --plans 12 --seeds 6 --csv $(KNOWN_MAP_CSV)
	$(PY) benchmarks/known_map_bound.py --buildings --seeds 3 --csv $(KNOWN_MAP_CSV)
	$(PY) benchmarks/bench_exploration.py --report --csv $(EXPLORATION_CSV) --bound $(KNOWN_MAP_CSV) \
		$(if $(wildcard $(EXPLORATION_PREVIOUS)),--previous $(EXPLORATION_PREVIOUS)) \
		$(if $(wildcard $(EXPLORATION_RERUN)),--rerun $(EXPLORATION_RERUN))

factor-calibration: $(STAMP)  ## docs/factor_calibration.md: every pose-graph factor against the truth (about 45 min on 2 cores; resumable)
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag default
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag relink \
		--set slam.relink_from_odometry=true
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag signed \
		--set slam.signed_normals=true
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag relink_signed \
		--set slam.relink_from_odometry=true --set slam.signed_normals=true
	# session 30 (another machine, aab259ce4d): the default made again there, the base of the scan links'
	# covariance scale 1 and 2 (4 is the default) on that machine
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag default_aab
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag linkcov1 \
		--set slam.scan_link_covariance_scale=1
	$(PY) benchmarks/bench_factor_calibration.py --plans 12 --buildings --seeds 3 --tag linkcov2 \
		--set slam.scan_link_covariance_scale=2
	$(PY) benchmarks/bench_factor_calibration.py --report
