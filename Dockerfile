# GPU image: CUDA toolchain, DREAMPlace built by the project's own script with --cuda, then the package.
#   docker build -t macrodiff-flow .
#   docker run --gpus all macrodiff-flow flow demo
# The same third_party/dreamplace/build.sh runs here as on a CPU machine (here it clones the pinned commit;
# pass a source folder with --build-arg DREAMPLACE_SRC=... copied into the context to build offline).
FROM nvidia/cuda:12.6.3-devel-ubuntu24.04

ARG CUDA_ARCH="8.0;8.6;8.9;9.0"
ARG DREAMPLACE_SRC=""
ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1 PYTHONUNBUFFERED=1
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3 python3-pip python3-dev git patch build-essential cmake flex bison libfl-dev \
        libboost-all-dev libcairo2-dev zlib1g-dev ca-certificates \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/macrodiff-flow
COPY pyproject.toml README.md ./
COPY flow ./flow
COPY macrodiff ./macrodiff
COPY third_party/dreamplace ./third_party/dreamplace
RUN python3 -m pip install --no-cache-dir torch==2.13.0 --index-url https://download.pytorch.org/whl/cu126 \
    && python3 -m pip install --no-cache-dir -e .
RUN if [ -n "$DREAMPLACE_SRC" ]; then SRC="--src $DREAMPLACE_SRC"; else SRC=""; fi; \
    PYTHON=python3 third_party/dreamplace/build.sh $SRC --cuda --cuda-arch "$CUDA_ARCH" \
    && rm -rf third_party/dreamplace/build
COPY tests ./tests
CMD ["flow", "demo", "--out", "/tmp/runs/demo"]
