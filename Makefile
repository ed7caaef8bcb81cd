# Two commands: `make reproduce` runs the main job, `make test` the whole test suite.
# Each creates .venv from pyproject.toml when it is missing or older than pyproject.toml.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin

.PHONY: reproduce test bench clean gallery

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

reproduce: $(VENV)/.installed
	$(BIN)/jointlab check
	MPLBACKEND=Agg $(BIN)/jointlab reproduce

test: $(VENV)/.installed-test
	MPLBACKEND=Agg $(BIN)/python -m pytest

# The benchmark suite, with its peers (the `peer` extra: roboticstoolbox-python, drake); writes
# BENCHMARKS.md and benchmarks.json.
$(VENV)/.installed-peer: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[peer]'
	touch $@ $(VENV)/.installed

bench: $(VENV)/.installed-peer
	MPLBACKEND=Agg $(BIN)/jointlab bench --markdown BENCHMARKS.md --json benchmarks.json

clean:
	rm -rf $(VENV) runs .pytest_cache

# The README's gallery under media/, made by the project's own commands.
GALLERY := runs/gallery
gallery: $(VENV)/.installed
	rm -rf $(GALLERY)
	MPLBACKEND=Agg $(BIN)/jointlab run experiments/regulation.toml --out $(GALLERY) --no-video
	MPLBACKEND=Agg $(BIN)/jointlab run experiments/tracking_mismatch.toml --out $(GALLERY) --force --no-video --controllers pp,pp_sm
	$(BIN)/jointlab video $(GALLERY)/tracking_mismatch --gif --size 320x240 --fps 12
	$(BIN)/jointlab video $(GALLERY)/regulation --size 640x480 --fps 10
	cp $(GALLERY)/regulation/plots/positions.png media/regulation_positions.png
	cp $(GALLERY)/tracking_mismatch/plots/pp_vs_pp_sm.png media/tracking_mismatch_pp_vs_pp_sm.png
	cp $(GALLERY)/tracking_mismatch/videos/grid.gif media/tracking_mismatch_pp_vs_pp_sm.gif
	$(BIN)/python -c "import sys, numpy as np, imageio_ffmpeg; from PIL import Image; \
	g = imageio_ffmpeg.read_frames(sys.argv[1]); w, h = next(g)['size']; \
	f = [x for i, x in zip(range(8), g)][-1]; \
	Image.fromarray(np.frombuffer(f, np.uint8).reshape(h, w, 3)).save(sys.argv[2])" \
	$(GALLERY)/regulation/videos/grid.mp4 media/regulation_grid_frame.png
	MPLBACKEND=Agg $(BIN)/jointlab run experiments/iiwa14_tracking_mismatch.toml --out $(GALLERY) --force --no-video --controllers fbl,pd,pp,pp_sm
	$(BIN)/jointlab video $(GALLERY)/iiwa14_tracking_mismatch --size 640x480 --fps 10
	$(BIN)/python -c "import sys, numpy as np, imageio_ffmpeg; from PIL import Image; \
	g = imageio_ffmpeg.read_frames(sys.argv[1]); w, h = next(g)['size']; \
	f = [x for i, x in zip(range(12), g)][-1]; \
	Image.fromarray(np.frombuffer(f, np.uint8).reshape(h, w, 3)).save(sys.argv[2])" \
	$(GALLERY)/iiwa14_tracking_mismatch/videos/grid.mp4 media/iiwa14_grid_frame.png
