# The README's two commands on a fresh debian:$SUITE-slim container (bookworm by default,
# or trixie), which (like a debootstrap minbase root, see scripts/check_fresh_debian.sh)
# lacks libatomic1, libLLVM and python3-venv; scripts/setup.sh must install them itself.
#   docker build [--build-arg SUITE=trixie] -t mimika-check . && docker run --rm mimika-check
ARG SUITE=bookworm
FROM debian:${SUITE}-slim
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        python3 python3-venv git ca-certificates \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /root/mimika
COPY . .
CMD ["bash", "-c", "bash scripts/demo.sh && bash scripts/test.sh"]
