# tubeguard in a container, from the repository root:
#   docker build -f deploy/Dockerfile -t tubeguard .
# Built by deploy/build.sh (as in the README) and installed from the .deb that cpack makes of
# that build, so the container holds exactly what the package installs on a host.
#
# Inside the container it listens on 0.0.0.0:8080, which needs a token (16 characters or more):
#   head -c 32 /dev/urandom | base64 >token
#   docker run -d -p 8080:8080 -v "$PWD/token:/run/secrets/tubeguard-token:ro" tubeguard
#   curl -H "Authorization: Bearer $(cat token)" localhost:8080/v1/sessions
# Other options go after the image name, e.g. `tubeguard serve --config ... --demo`; logs
# (one line per event) with `docker logs`.

FROM debian:12 AS build
WORKDIR /src
COPY . .
RUN deploy/build.sh /build -DTUBEGUARD_BUILD_TESTS=OFF \
 && cpack -G DEB --config /build/CPackConfig.cmake -B /build/pkg

FROM debian:12
COPY --from=build /build/pkg/tubeguard_*.deb /tmp/
# apt resolves the package's Depends (shared libraries, adduser, fonts); postinst makes the
# tubeguard user. The state directory is what systemd's StateDirectory= makes on a host.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      curl /tmp/tubeguard_*.deb \
 && rm -rf /var/lib/apt/lists/* /tmp/tubeguard_*.deb \
 && install -d -o tubeguard -g tubeguard -m 0750 /var/lib/tubeguard
USER tubeguard
WORKDIR /var/lib/tubeguard
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s \
  CMD curl -fsS http://127.0.0.1:8080/v1/health || exit 1
# The packaged configuration, with the command line (which wins) opening it to the network.
ENTRYPOINT ["/usr/bin/tubeguard"]
CMD ["serve", "--config", "/etc/tubeguard/tubeguard.conf", "--listen", "0.0.0.0:8080", \
     "--token-file", "/run/secrets/tubeguard-token"]
