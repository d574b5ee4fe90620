#!/bin/sh
# Turns the text of `tubeguard --help` into the man page: deploy/manpage.sh HELP.txt OUT.1
# writes OUT.1 and OUT.1.gz. The text's own layout is the markup, so that both stay one source:
#   line 1 (and what follows up to a blank line)   "tubeguard VERSION - summary": NAME
#   "Heading:" at column 0                          a section ("Usage:" becomes SYNOPSIS)
#   2-space lines in Usage                          the synopsis, as they are
#   "  --opt ARG   text" (two or more spaces)       a tagged paragraph: option, description
#   lines indented further                          continue the item or paragraph above
#   other 2-space lines                             running text
# Only POSIX awk and gzip (both in every Debian system).
set -eu
help=$1
out=$2

awk '
function esc(s,    r, i, c) {
  r = ""
  for (i = 1; i <= length(s); i++) {
    c = substr(s, i, 1)
    if (c == "\\") c = "\\e"
    else if (c == "-") c = "\\-"
    r = r c
  }
  return r
}
function text(s) {
  sub(/^ +/, "", s)
  s = esc(s)
  if (s ~ /^[.\047]/) s = "\\&" s
  print s
}
function end_nf() { if (nf) { print ".fi"; nf = 0 } }
NR == 1 {
  version = $2
  sub(/^tubeguard [^ ]+ - /, "")
  name = $0
  state = "name"
  next
}
state == "name" {
  if ($0 != "") { name = name " " $0; next }
  printf ".TH TUBEGUARD 1 \"\" \"tubeguard %s\" \"User Commands\"\n", version
  print ".nh"
  print ".SH NAME"
  print "tubeguard \\- " esc(name)
  state = "body"
  next
}
/^[^ ].*:$/ {
  end_nf()
  section = substr($0, 1, length($0) - 1)
  print ".SH " toupper(section == "Usage" ? "Synopsis" : section)
  mode = ""
  next
}
/^$/ { end_nf(); mode = ""; next }
section == "Usage" {
  if (!nf) { print ".nf"; nf = 1 }
  s = substr($0, 3)
  s = esc(s)
  if (s ~ /^[.\047]/) s = "\\&" s
  print s
  next
}
/^  -/ {
  s = substr($0, 3)
  i = index(s, "  ")
  term = i ? substr(s, 1, i - 1) : s
  desc = i ? substr(s, i) : ""
  n = split(term, w, " ")
  t = "\\fB" esc(w[1]) "\\fR"
  for (k = 2; k <= n; k++) t = t " \\fI" esc(w[k]) "\\fR"
  print ".TP"
  print t
  if (desc != "") text(desc)
  mode = "item"
  next
}
/^    / { text($0); next }
/^  / {
  if (mode == "item") print ".PP"
  mode = "text"
  text($0)
  next
}
{ text($0) }
END { end_nf() }
' "$help" >"$out.tmp"
mv "$out.tmp" "$out"
# -n: no name or time stamp in the archive, so that the package is reproducible.
gzip -9nc "$out" >"$out.gz"
