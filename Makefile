# handsyn: `make demo` sets everything up and runs the demo; `make test` sets everything up and runs the tests;
# `make results` regenerates docs/results and docs/images (needs ../shared/data, or SHARED_DATA=/path/to/it; hours
# on 2 cores, see below).
PYTHON ?= python3
SHARED_DATA ?= ../shared/data
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.handsyn-installed

.PHONY: setup demo test bench results results-static results-olikkal results-emg results-synergy-control \
	results-mimicry results-body results-dynamic images clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# every extra (sim, video, social, mcap, lsl, ray, hmmlearn: docs/install.md) and the test tools; the core
	# alone is `pip install .`. The MediaPipe hand and pose models ship inside the package.
	$(BIN)/python -m pip install -q -e '.[all,test]'
	touch $(STAMP)

demo: setup
	$(BIN)/handsyn demo -o demo_out

# The tests run with an empty HOME and cache folders of their own (removed afterwards), so nothing a
# developer's home folder holds (a Ray token, a matplotlib cache, a config file) can make them pass; numba's
# compiled kernels are cached in the venv (keyed by source file and time, so never stale); the Ray and handsyn
# variables of the caller's shell are not passed on either.
TEST_ENV = -u RAY_ADDRESS -u RAY_AUTH_TOKEN -u RAY_AUTH_TOKEN_PATH -u RAY_AUTH_MODE \
	-u HANDSYN_ROBOT_MODELS -u HANDSYN_ROBOTS -u HANDSYN_HAND_MODEL -u HANDSYN_NO_JIT

PYTEST_ARGS ?= -n 2 --dist loadgroup -q

test: setup
	@home=$$(mktemp -d "$${TMPDIR:-/tmp}/handsyn-test-home.XXXXXX"); \
	echo "make test: HOME=$$home (empty; removed afterwards)"; \
	env $(TEST_ENV) HOME="$$home" XDG_CACHE_HOME="$$home/.cache" XDG_CONFIG_HOME="$$home/.config" \
	    XDG_DATA_HOME="$$home/.local/share" MPLCONFIGDIR="$$home/.config/matplotlib" \
	    NUMBA_CACHE_DIR="$(abspath $(VENV))/numba-cache" \
	    $(BIN)/python -m pytest $(PYTEST_ARGS); \
	rc=$$?; rm -rf "$$home"; exit $$rc

bench: setup
	$(BIN)/python benchmarks/bench_static.py
	$(BIN)/python benchmarks/bench_hand.py

# `make results` regenerates every folder of docs/results, then docs/images; one folder: make results-NAME.
# Each results folder is rewritten whole (nothing of an earlier run survives) and records the commit that made it
# (scripts/provenance.py: commit, dirty, date, the command, the make target), in its JSON files, or for files that
# cannot hold it (CSV, PNG, Markdown) in a JSON file beside them. Every input the requested targets read under
# $(SHARED_DATA) is checked before anything runs or is deleted: a missing one stops make at once, naming it and the
# override (make results SHARED_DATA=/path/to/shared/data). results-dynamic also needs PyTorch (the extra
# train-net) for its `net` experiment; DYNAMIC_ONLY='shrec history ...' reruns only those experiments (in place).
# Wall time measured here (2 cores shared with other jobs; nice -n 10), 2026-12-24 at load average about 3:
# static 2 min, olikkal 1 min, emg 2 min, synergy-control 1 min, mimicry 7 min, body 2 min, dynamic 21 min without
# net (net about 40 min more with PyTorch; not run whole: see docs/results/dynamic/README.md), images 3 min; at
# load average 5-8 about 3 times as long.
RESULTS_PARTS := static olikkal emg synergy-control mimicry body dynamic
RESULTS_INPUTS_static := asl_letters/asl_letters.csv mediapipe_keypoints/keypoint.csv
RESULTS_INPUTS_olikkal := asl_letters/asl_letters.csv hand_media/human_hand_video.mp4
RESULTS_INPUTS_emg := emg_3dc emg_myo
RESULTS_INPUTS_synergy-control := cyberglove_grasps/reach_to_grasp.npz
RESULTS_INPUTS_mimicry := robot_hands hand_media/samples_gesture_test_video.mp4
RESULTS_INPUTS_body := kinect_skeletons/MSRAction3D kinect_skeletons/UTKinect
RESULTS_INPUTS_dynamic := shrec17 mediapipe_keypoints/point_history.csv mediapipe_keypoints/keypoint.csv
RESULTS_INPUTS_images := robot_hands hand_media/samples_gesture_test_video.mp4
results_requested := $(if $(filter results,$(MAKECMDGOALS)),$(RESULTS_PARTS) images,\
	$(patsubst results-%,%,$(filter $(RESULTS_PARTS:%=results-%),$(MAKECMDGOALS))) \
	$(filter images,$(MAKECMDGOALS)))
results_missing := $(strip $(foreach p,$(sort $(foreach t,$(results_requested),$(RESULTS_INPUTS_$(t)))),\
	$(if $(wildcard $(SHARED_DATA)/$(p)),,$(SHARED_DATA)/$(p))))
ifneq ($(results_missing),)
$(error make $(MAKECMDGOALS): $(if $(wildcard $(SHARED_DATA)),input not found: $(results_missing),the shared data \
folder SHARED_DATA=$(SHARED_DATA) does not exist); nothing was run or deleted. SHARED_DATA defaults to \
../shared/data (beside the repository): point it at yours, e.g. make $(MAKECMDGOALS) SHARED_DATA=/path/to/shared/data)
endif
# what each results file records as the make command that made it
RESULTS_MAKE = make $@$(if $(filter ../shared/data,$(SHARED_DATA)),, SHARED_DATA=$(SHARED_DATA))$(if \
	$(and $(filter results-dynamic,$@),$(DYNAMIC_ONLY)), DYNAMIC_ONLY="$(DYNAMIC_ONLY)")
RUN = HANDSYN_RESULTS_TARGET='$(RESULTS_MAKE)' $(BIN)/python
DYNAMIC_ONLY ?=

results: results-static results-olikkal results-emg results-synergy-control results-mimicry results-body \
	results-dynamic images

results-static: setup
	rm -rf docs/results/static
	$(RUN) benchmarks/bench_static.py --shared $(SHARED_DATA) --out docs/results/static
	$(RUN) scripts/provenance.py stamp docs/results/static/results.json \
	    --command "python benchmarks/bench_static.py --shared $(SHARED_DATA) --out docs/results/static"

results-olikkal: setup
	rm -rf docs/results/olikkal
	$(RUN) -m handsyn synergies reproduce-olikkal -o docs/results/olikkal \
	    --asl-letters $(SHARED_DATA)/asl_letters/asl_letters.csv \
	    --movement $(SHARED_DATA)/hand_media/human_hand_video.mp4
	$(RUN) scripts/provenance.py stamp docs/results/olikkal/results.json \
	    --command "handsyn synergies reproduce-olikkal -o docs/results/olikkal \
	--asl-letters $(SHARED_DATA)/asl_letters/asl_letters.csv --movement $(SHARED_DATA)/hand_media/human_hand_video.mp4"

results-emg: setup
	rm -rf docs/results/emg
	$(RUN) scripts/evaluate_emg.py --data $(SHARED_DATA) --out docs/results/emg

results-synergy-control: setup
	rm -rf docs/results/synergy-control
	$(RUN) scripts/synergy_control.py --data $(SHARED_DATA)/cyberglove_grasps -o docs/results/synergy-control \
	    --no-paired-tables

results-mimicry: setup
	rm -rf docs/results/mimicry_ceiling
	HANDSYN_ROBOT_MODELS=$(SHARED_DATA)/robot_hands $(RUN) scripts/mimicry_bound.py --shared $(SHARED_DATA) \
	    -o docs/results/mimicry_ceiling
	rm -rf docs/results/mimicry   # after the ceiling: its table quotes it
	HANDSYN_ROBOT_MODELS=$(SHARED_DATA)/robot_hands $(RUN) scripts/mimicry.py --shared $(SHARED_DATA) \
	    -o docs/results/mimicry
	rm -rf docs/results/robot_follows_person   # the by-eye labels and the closure check (issue 19)
	HANDSYN_ROBOT_MODELS=$(SHARED_DATA)/robot_hands $(RUN) scripts/robot_follows_person.py --shared $(SHARED_DATA) \
	    -o docs/results/robot_follows_person

BODY_OUT := docs/results/body
BODY_TABLE2 = evaluate-body --data $(SHARED_DATA)/kinect_skeletons/MSRAction3D --format msr3d \
	--samples-per-class 4,6,8,10,12,14 --splits 5 -o $(BODY_OUT)
METRIC_LEARN_PYTHON ?=
BODY_BENCH = benchmarks/bench_body.py --data $(SHARED_DATA) --parts fit,predict \
	$(if $(METRIC_LEARN_PYTHON),--metric-learn-python $(METRIC_LEARN_PYTHON)) -o $(BODY_OUT)/bench_body.csv
BODY_BENCH_LIVE = benchmarks/bench_body.py --data $(SHARED_DATA) --parts live -o $(BODY_OUT)/bench_body_live.csv

results-body: setup
	rm -rf $(BODY_OUT)
	$(RUN) -m handsyn $(BODY_TABLE2)
	$(RUN) scripts/provenance.py record $(BODY_OUT)/table2.json --command "handsyn $(BODY_TABLE2)" \
	    $(BODY_OUT)/table2.csv $(BODY_OUT)/table3.csv $(BODY_OUT)/table2.png
	$(RUN) scripts/evaluate_body.py --data $(SHARED_DATA) --out $(BODY_OUT)
	$(RUN) scripts/select_social_gate.py --data $(SHARED_DATA)/kinect_skeletons/UTKinect \
	    -o $(BODY_OUT)/social_gate.json
	$(RUN) scripts/select_social_gate.py --data $(SHARED_DATA)/kinect_skeletons/UTKinect --idle \
	    -o $(BODY_OUT)/social_gate_idle.json
	$(RUN) $(BODY_BENCH)
	$(RUN) $(BODY_BENCH_LIVE)
	$(RUN) scripts/provenance.py record $(BODY_OUT)/bench_body.json \
	    --command "python $(BODY_BENCH); python $(BODY_BENCH_LIVE)" $(BODY_OUT)/bench_body.csv $(BODY_OUT)/bench_body_live.csv

results-dynamic: setup
	$(if $(DYNAMIC_ONLY),,rm -rf docs/results/dynamic)
	$(RUN) scripts/evaluate_dynamic.py --data $(SHARED_DATA) --out docs/results/dynamic \
	    $(if $(DYNAMIC_ONLY),--only $(DYNAMIC_ONLY))

images: setup
	$(RUN) scripts/make_images.py --out docs/images --shared $(SHARED_DATA)
	$(RUN) scripts/provenance.py record docs/images/provenance.json \
	    --command "python scripts/make_images.py --out docs/images --shared $(SHARED_DATA)" \
	    docs/images/side_by_side.png docs/images/demo_frame.png docs/images/robots_grid.png

clean:
	rm -rf $(VENV) demo_out .pytest_cache .hypothesis
