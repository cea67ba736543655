#!/bin/sh
# tests/check-avx2-isolation.sh LIB: every function of the built library LIB that holds AVX
# (VEX-encoded) instructions must be a copy meant for AVX2 only: the reference caster's march for
# render_detail::Avx2Isa (ReferenceTileAvx2.cpp) or a target_clones ".avx2" clone, both of which
# run only on CPUs that report AVX2. A baseline function with AVX2 code (an inline function whose
# AVX2 copy the linker kept for everyone) would fault on a CPU without AVX2. Also fails when no
# Avx2Isa march is found, i.e. when the build lost it.
#
# Clang's -fsanitize=function (in the UBSan build) opens each function with "jmp .+8" over a
# type hash: data, which objdump decodes as instructions, VEX ones when the hash starts with 0xc5
# (seen once: a false "AVX2 code" in std::vector<TypeDesc>::_S_check_init_len). What lies before
# that jump's target is skipped (addresses compared as hex text of one length).
set -eu
objdump -d --no-show-raw-insn -C "$1" | awk '
/^[0-9a-f]+ <.*>:$/ { name = $0; first = 1; skipTo = ""; next }
/^ +[0-9a-f]+:\t/ {
    split($0, f, "\t")
    addr = f[1]; gsub(/[ :]/, "", addr)
    if (first && f[2] ~ /^jmp +[0-9a-f]+ <.*\+0x8>$/) {
        split(f[2], j, " +"); skipTo = j[2]; first = 0; next
    }
    first = 0
    if (skipTo != "" && length(addr) == length(skipTo) && addr < skipTo) next
    if (f[2] ~ /^v[a-z]/ && !(name in seen)) {
        seen[name] = 1
        if (name ~ /Avx2Isa/) { ok++; march++ }
        else if (name ~ /\[clone \.avx2/) ok++
        else { bad++; print "AVX2 code outside an AVX2-only copy: " name }
    }
}
END {
    printf "%d functions with AVX2 code (%d of the Avx2Isa march), %d outside the AVX2-only copies\n", ok + bad, march, bad
    if (bad > 0 || march == 0) exit 1
}'
