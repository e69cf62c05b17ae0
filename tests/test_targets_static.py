"""The static analysis gate (tvlqg.tools.static_check) finds planted defects with each of its
three analysers, and passes clean code: so a clean run of `make static-check` means something."""

from __future__ import annotations

from tvlqg.tools.static_check import analyse_folder

CLEAN = """#include <stddef.h>
int clean_sum(const int *v, size_t n)
{
    int s = 0;
    size_t i;
    if (v == NULL) {
        return 0;
    }
    for (i = 0; i < n; ++i) {
        s += v[i];
    }
    return s;
}
"""

# each defect is one that its analyser is documented to find; all three compile cleanly under
# the project's warning flags, so only the analysers can report them
OUT_OF_BOUNDS = """int oob_read(void)
{
    int a[4] = {1, 2, 3, 4};
    int i;
    int s = 0;
    for (i = 0; i <= 4; ++i) {
        s += a[i];
    }
    return s;
}
"""

NULL_DEREF = """#include <stddef.h>
static int *maybe(int flag, int *p)
{
    return flag ? p : NULL;
}
int null_deref(int flag, int *p)
{
    int *q = maybe(flag, p);
    if (q == NULL) {
        return *q;
    }
    return 0;
}
"""


def test_clean_code_passes(tmp_path):
    (tmp_path / "clean.c").write_text(CLEAN)
    assert analyse_folder(tmp_path, [tmp_path]) == []


def test_planted_defects_are_found_by_each_analyser(tmp_path):
    (tmp_path / "oob.c").write_text(OUT_OF_BOUNDS)
    (tmp_path / "null.c").write_text(NULL_DEREF)
    findings = analyse_folder(tmp_path, [tmp_path])
    text = "\n".join(findings)
    assert "cppcheck" in text
    assert any(f.startswith("gcc -fanalyzer null.c") for f in findings), text
    assert any(f.startswith("clang --analyze null.c") for f in findings), text
