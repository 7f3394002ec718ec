# warptrace: `make render` and `make test` do all the set-up they need.
#   make render      .venv (bpy 5.3, Python 3.13), then render blend_scenes/cornell_box.blend to out/
#   make test        the test suite in .venv (with the package's portable kernels built, as it ships); the
#                    command-line test uses Debian's blender where installed
#   make test-slow   the long cases (marked slow: 8K renders)
#   make test-bpy50  the same suite with bpy 5.0.1 on Python 3.11 (.venv-bpy50)
#   make test-gui    Blender's window under Xvfb only (tests/test_gui.py: panels, Rendered viewport, previews)
#   make refs        re-render the Cycles references in blend_scenes/refs/ (minutes; fidelity-refs: those only)
#   make scenes      rebuild the .blend files with Debian's blender 3.4 (files that every version opens)
#   make bench       speed against error: warptrace, Cycles and Mitsuba 3 (benchmarks/results/)
#   make kernels     the portable CPU kernels the package ships (a first render that compiles nothing)
#   make extension   dist/: Blender 4.2+ extension zips (Linux, Windows, macOS; warp-lang bundled), legacy-zip

SHELL := /bin/bash
PY313 ?= $(firstword $(wildcard $(shell pyenv root 2>/dev/null)/versions/3.13*/bin/python3) $(shell command -v python3.13))
PY311 ?= $(firstword $(shell command -v python3.11) $(shell command -v python3))
BLENDER ?= $(shell command -v blender)
PYTEST_ARGS ?=
PORTABLE := addon/kernels/portable/built

.PHONY: render test test-slow test-bpy50 refs fidelity-refs fidelity-scenes scenes bench clean

.venv/ready: requirements.txt
	@test -n "$(PY313)" || { echo "Python 3.13 is needed for bpy 5.3 (pyenv install 3.13)"; exit 1; }
	rm -rf .venv && $(PY313) -m venv .venv
	.venv/bin/pip install -q -r requirements.txt
	touch $@

.venv-bpy50/ready: requirements-bpy50.txt
	rm -rf .venv-bpy50 && $(PY311) -m venv .venv-bpy50
	.venv-bpy50/bin/pip install -q -r requirements-bpy50.txt
	touch $@

# numpy and Warp for Debian's blender, whose system Python has neither (only where blender is installed).
.blender-py/ready: requirements-blender34.txt
	rm -rf .blender-py
	$(PY311) -m pip install -q --target .blender-py -r requirements-blender34.txt
	touch $@

BLENDER_PY := $(if $(BLENDER),.blender-py/ready)

render: .venv/ready
	.venv/bin/python tools/render_blend.py blend_scenes/cornell_box.blend out/cornell_box

test: .venv/ready $(BLENDER_PY) $(PORTABLE)
	.venv/bin/python -m pytest tests -m "not slow" $(PYTEST_ARGS)

test-slow: .venv/ready $(BLENDER_PY) $(PORTABLE)
	.venv/bin/python -m pytest tests -m slow $(PYTEST_ARGS)

test-bpy50: .venv-bpy50/ready $(BLENDER_PY) $(PORTABLE)
	.venv-bpy50/bin/python -m pytest tests -m "not slow" $(PYTEST_ARGS)

# Also part of `make test`, which .ci/run runs (with WARPTRACE_REQUIRE_CLI=1: a missing blender or xvfb fails).
.PHONY: test-gui
test-gui: .venv/ready $(BLENDER_PY) $(PORTABLE)
	.venv/bin/python -m pytest tests/test_gui.py $(PYTEST_ARGS)

FIDELITY := $(filter-out library_nodes,$(basename $(notdir $(wildcard blend_scenes/fidelity/*.blend))))

refs: .venv/ready
	.venv/bin/python tools/render_cycles_reference.py blend_scenes/cornell_box.blend \
		blend_scenes/refs/cornell_box_cycles.exr --size 64 --samples 8192 --runs 4
	$(MAKE) fidelity-refs

fidelity-refs: .venv/ready
	for s in $(FIDELITY); do .venv/bin/python tools/render_cycles_reference.py \
		blend_scenes/fidelity/$$s.blend blend_scenes/refs/fidelity_$$s.exr --size 64 --samples 1024 --runs 4 \
		--diffuse-stand-ins \
		|| exit 1; done

scenes:
	$(BLENDER) -b --factory-startup --python blend_scenes/build_cornell_box.py
	$(BLENDER) -b --factory-startup --python blend_scenes/hard/build_hard_scenes.py
	$(MAKE) fidelity-scenes

# Fidelity scenes use Blender 4.1+ light settings: built with the main target's bpy (5.3).
fidelity-scenes: .venv/ready
	.venv/bin/python blend_scenes/fidelity/build_fidelity_scenes.py

# Speed against error, warptrace vs Cycles vs Mitsuba 3 (tens of minutes; not part of make test).
.venv/bench-ready: .venv/ready requirements-bench.txt
	.venv/bin/pip install -q -r requirements-bench.txt
	dpkg -s libllvm19 >/dev/null 2>&1 || apt-get install -y -q libllvm19
	touch $@

bench: .venv/bench-ready
	.venv/bin/python blend_scenes/bench/build_bench_scenes.py
	$(MAKE) kernels
	.venv/bin/python benchmarks/bench.py $(BENCH_ARGS)

# The portable CPU kernels the package ships (addon/kernels/portable.py), for the feature sets of the bench and
# fidelity scenes; rebuilt when a kernel's source changes.
$(PORTABLE): .venv/ready $(shell find addon/kernels -name "*.py") $(wildcard blend_scenes/*.blend blend_scenes/*/*.blend)
	.venv/bin/python tools/build_portable_kernels.py
	touch $@

.PHONY: kernels
kernels: $(PORTABLE)

# Install zips in dist/ (tools/build_extension.py): an extension per platform with warp-lang's wheel (downloaded
# once into dist/wheels/), and the legacy add-on zip for Blender 3.4 to 4.1 (module warptrace).
.PHONY: extension legacy-zip
extension: $(PORTABLE)
	$(PY311) tools/build_extension.py

legacy-zip: $(PORTABLE)
	$(PY311) tools/build_extension.py --legacy-only

clean:
	rm -rf out .pytest_cache
