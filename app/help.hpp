// The text of `tubeguard --help` (server/help.txt, embedded at build time). The man page
// tubeguard.1 is generated from the same file.
#pragma once

namespace tubeguard::app {
const char* help_text();
}
