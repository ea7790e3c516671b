#!/usr/bin/env python3
"""BehaviorTree.CPP 4.8.2 load oracle (via PyPI behaviortreepy 0.1.4).

Usage:
    btcpp_oracle.py [--library data/primitives/pal_v1.json] [--tick] [--timeout S]
                    [--no-shim] [--stack-mb N] [--family] [-j N] [FILE...]

With FILE arguments each file is one XML case (id = the path). Without, JSONL
lines {"id": ..., "xml": ...} are read from stdin. One JSON line is written per
case:

    {"id", "loads", "error"}            always
    "family"                            with --family (docs/btcpp-rules.md; null when it loads)
    "warnings"                          when BT.CPP printed on stdout
    "crashed": true                     when the worker process died
    "timed_out": true                   when the case ran past --timeout
    "tick", "tick_error"                with --tick

Each case runs in a child forked from this (warm) process, on a fresh
BehaviorTreeFactory that has every library primitive registered as a simple
action and every library condition as a simple condition (both return
SUCCESS). The loading code runs on a thread with a small stack (2 MB by
default), so the unbounded recursion of a SubTree cycle ends in SIGSEGV quickly;
the parent reports that as loads:false, crashed:true.

Port shim (docs/btcpp-rules.md, "The oracle"): Python cannot declare ports, so before
parsing, the attribute `obj` is renamed to `_oracle_port_obj` on start tags that
resolve to an obj-bearing library node (compact `<GRASP obj=..>`, or explicit
`<Action|Condition|Control|Decorator ID="GRASP" obj=..>`). The rename is done
on the raw bytes, following tinyxml2's tokenisation (comments, CDATA,
declarations, `<!...>` and quoted values are skipped), so line numbers and
everything else are unchanged. `--no-shim` disables it.

Families (--family) follow BT.CPP's message prefixes, matched as substrings,
plus: include (FILE_NOT_FOUND / <include> / ros_pkg messages); missing-id also
for "The attribute [ID] is mandatory" (root-level explicit tag with a model);
subtree-model also for "Missing attribute [name] in port (SubTree model)";
script also for bare script-parser diagnostics ("error: while parsing
Grammar::...", "Empty Script"), which Script/ScriptCondition/Precondition emit
without the "Error in the script" prefix; subtree-cycle for a crashed worker.
Anything else that fails is "other"; null when it loads or no verdict exists.

-j N runs N workers at once (default: CPU count, at most 8); output stays in
input order. A case with no verdict (timeout while loading, unreadable file,
bad input line) has "loads": null.

Exit status: 0 when every case was processed, 2 on bad input lines or unreadable files.

Python 3.11+, stdlib only besides behaviortreepy.
"""

import argparse
import collections
import json
import os
import select
import signal
import sys
import time

DEFAULT_LIBRARY = os.path.join(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    "data", "primitives", "pal_v1.json")

SHIM_NAME = b"_oracle_port_obj"
EXPLICIT_TAGS = {b"Action", b"Condition", b"Control", b"Decorator"}

# --------------------------------------------------------------------------
# error families (docs/btcpp-rules.md); first match wins, substring match
# --------------------------------------------------------------------------

FAMILY_PATTERNS = [
    ("include", ("XML_ERROR_FILE_NOT_FOUND", "<include>", "ros_pkg")),
    ("xml-parse", ("Error parsing the XML:", "Invalid XML: missing root element")),
    ("root-name", ("The XML must have a root node called <root>",)),
    ("blackboard-type", ("The creation of the tree failed because the port [",)),
    ("subtree-model", ("In the <TreeNodesModel> the <Subtree ID=", "in port (SubTree model)")),
    ("subtree-cycle", ("Recursive behavior tree cycle detected",)),
    ("reserved-id", ("must not use the name of a registered Node",)),
    ("missing-id", ("must have the attribute [ID]", "Attribute [ID] is not allowed",
                    "The attribute [ID] is mandatory")),
    ("unknown-node", ("Node not recognized:", "Unknown node type:", "is not a registered node")),
    ("child-count", ("must have exactly 1 child", "must have 1 or more children",
                     "must not have any child", "should not have any child")),
    ("main-tree", ("[main_tree_to_execute] was not specified correctly",
                   "Can't find a tree with name:")),
    ("undeclared-port", ("a port with name [",)),
    ("bad-port-value", ("can not be converted to", "invalid bool conversion")),
    ("script", ("Error in the script", "Missing port [code]", "Missing parameter [if]",
                "error: while parsing Grammar::", "Empty Script")),
]


def error_family(loads, error, crashed=False):
    """Family of a load failure (docs/btcpp-rules.md); None when it loads."""
    if loads or loads is None:
        return None
    if crashed:
        return "subtree-cycle"  # 4.8.2 only crashes on SubTree recursion
    msg = error or ""
    for fam, pats in FAMILY_PATTERNS:
        for p in pats:
            if p in msg:
                return fam
    return "other"


# --------------------------------------------------------------------------
# library
# --------------------------------------------------------------------------

def load_library(path):
    with open(path, encoding="utf-8") as f:
        lib = json.load(f)
    actions = dict(lib.get("primitives", {}))
    conditions = dict(lib.get("conditions", {}))
    obj_nodes = set()
    for table in (actions, conditions):
        for name, spec in table.items():
            if "obj" in (spec.get("params") or {}):
                obj_nodes.add(name.encode("utf-8"))
    return sorted(actions), sorted(conditions), obj_nodes


# --------------------------------------------------------------------------
# port shim (textual, on bytes, following tinyxml2's tokeniser)
# --------------------------------------------------------------------------

_WS = b" \t\n\r\v\f"  # tinyxml2 uses isspace()


def _name_start(c):
    # tinyxml2 XMLUtil::IsNameStartChar (bytes >= 128 are accepted)
    return c >= 128 or (65 <= c <= 90) or (97 <= c <= 122) or c in (58, 95)


def _name_char(c):
    return _name_start(c) or (48 <= c <= 57) or c in (45, 46)


_ENTITIES = {"amp": "&", "lt": "<", "gt": ">", "quot": '"', "apos": "'"}


def decode_attr_value(raw):
    """tinyxml2's attribute value processing: CRLF normalisation, the 5
    predefined entities and numeric character references; unknown entities
    are kept as they are."""
    s = raw.decode("utf-8", "surrogateescape").replace("\r\n", "\n").replace("\r", "\n")
    out = []
    i = 0
    n = len(s)
    while i < n:
        c = s[i]
        if c == "&":
            k = s.find(";", i + 1)
            if k > 0:
                ent = s[i + 1:k]
                if ent in _ENTITIES:
                    out.append(_ENTITIES[ent])
                    i = k + 1
                    continue
                try:
                    if ent[:2] in ("#x", "#X"):
                        out.append(chr(int(ent[2:], 16)))
                        i = k + 1
                        continue
                    if ent[:1] == "#" and ent[1:].isdigit():
                        out.append(chr(int(ent[1:])))
                        i = k + 1
                        continue
                except (ValueError, OverflowError):
                    pass
        out.append(c)
        i += 1
    return "".join(out)


def _parse_start_tag(data, p):
    """data[p] is the first byte of an element name. Returns
    (end_pos, tag, [(attr_name, name_start, name_end, raw_value)], ok)."""
    n = len(data)
    q = p
    while q < n and _name_char(data[q]):
        q += 1
    tag = data[p:q]
    attrs = []
    while True:
        while q < n and data[q] in _WS:
            q += 1
        if q >= n:
            return q, tag, attrs, False
        c = data[q]
        if c == 62:  # '>'
            return q + 1, tag, attrs, True
        if c == 47:  # '/'
            return q + 1, tag, attrs, q + 1 < n and data[q + 1] == 62
        if not _name_start(c):
            return q, tag, attrs, False
        a0 = q
        while q < n and _name_char(data[q]):
            q += 1
        a1 = q
        while q < n and data[q] in _WS:
            q += 1
        if q >= n or data[q] != 61:  # '='
            return q, tag, attrs, False
        q += 1
        while q < n and data[q] in _WS:
            q += 1
        if q >= n or data[q] not in (34, 39):
            return q, tag, attrs, False
        quote = data[q]
        e = data.find(bytes([quote]), q + 1)
        if e < 0:
            return n, tag, attrs, False
        attrs.append((data[a0:a1], a0, a1, data[q + 1:e]))
        q = e + 1


# Markup that holds no element, by its opener and closer, in the order tinyxml2 tries them.
_SKIPPED = ((b"<!--", b"-->"), (b"<![CDATA[", b"]]>"), (b"<?", b"?>"), (b"<!", b">"))


def apply_obj_shim(data, obj_nodes):
    """Rename attribute `obj` to `_oracle_port_obj` on start tags that resolve
    to an obj-bearing library node. `data` is bytes; returns (bytes, count)."""
    if b"obj" not in data:
        return data, 0
    n = len(data)
    i = 0
    spans = []
    while True:
        j = data.find(b"<", i)
        if j < 0:
            break
        skipped = next(((o, c) for o, c in _SKIPPED if data.startswith(o, j)), None)
        if skipped:
            opener, closer = skipped
            k = data.find(closer, j + len(opener))
            if k < 0:
                break
            i = k + len(closer)
        else:
            # tinyxml2 treats every other '<' as an element and skips
            # whitespace before the name ("< GRASP/>" is an element GRASP)
            p = j + 1
            while p < n and data[p] in _WS:
                p += 1
            if p >= n or not _name_start(data[p]):
                i = j + 1  # end tag ('/') or a parse error
                continue
            end, tag, attrs, _ok = _parse_start_tag(data, p)
            hit = tag in obj_nodes
            if not hit and tag in EXPLICIT_TAGS:
                for name, _a0, _a1, raw in attrs:
                    if name == b"ID":
                        hit = decode_attr_value(raw).encode("utf-8", "surrogateescape") in obj_nodes
                        break
            if hit:
                spans.extend((a0, a1) for name, a0, a1, _raw in attrs if name == b"obj")
            i = max(end, j + 1)
    if not spans:
        return data, 0
    out = []
    last = 0
    for a0, a1 in spans:
        out.append(data[last:a0])
        out.append(SHIM_NAME)
        last = a1
    out.append(data[last:])
    return b"".join(out), len(spans)


# --------------------------------------------------------------------------
# worker (runs in the forked child)
# --------------------------------------------------------------------------

class Ctx:
    pass


def _child_main(ctx, xml_bytes, res_fd, out_fd):
    """Never returns."""
    code = 0
    try:
        os.dup2(out_fd, 1)
        import threading
        bt = ctx.bt

        def emit(obj):
            data = (json.dumps(obj) + "\n").encode("utf-8")
            while data:
                w = os.write(res_fd, data)
                data = data[w:]

        def work():
            ok = lambda _node: bt.NodeStatus.SUCCESS  # noqa: E731
            try:
                factory = bt.BehaviorTreeFactory()
                for name in ctx.actions:
                    factory.register_simple_action(name, ok)
                for name in ctx.conditions:
                    factory.register_simple_condition(name, ok)
            except BaseException as e:  # noqa: BLE001
                emit({"phase": "setup", "error": "oracle: setup failed: %s: %s" % (type(e).__name__, e)})
                return
            try:
                tree = factory.create_tree_from_text(xml_bytes)
            except BaseException as e:  # noqa: BLE001
                emit({"phase": "load", "loads": False, "error": str(e)})
                return
            emit({"phase": "load", "loads": True})
            if ctx.tick:
                try:
                    st = tree.tick_while_running(1)
                    emit({"phase": "tick", "tick": bt.to_string(st), "tick_error": None})
                except BaseException as e:  # noqa: BLE001
                    emit({"phase": "tick", "tick": "EXCEPTION", "tick_error": str(e)})

        threading.stack_size(ctx.stack_bytes)
        t = threading.Thread(target=work)
        t.start()
        t.join()
    except BaseException:  # noqa: BLE001
        code = 3
    finally:
        try:
            ctx.libc_fflush(None)
        except BaseException:  # noqa: BLE001
            pass
        os._exit(code)


def _make_libc_fflush():
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        f = libc.fflush
        f.argtypes = [ctypes.c_void_p]
        return f
    except Exception:  # noqa: BLE001
        return lambda _x: 0


def _new_out_fd():
    try:
        return os.memfd_create("btcpp_oracle_stdout")
    except (AttributeError, OSError):
        import tempfile
        fd, path = tempfile.mkstemp(prefix="btcpp_oracle_")
        os.unlink(path)
        return fd


def start_case(ctx, case_id, xml):
    """Fork a worker for one case; returns a handle for finish_case."""
    if isinstance(xml, str):
        data = xml.encode("utf-8", "surrogatepass")
    else:
        data = xml
    if ctx.shim:
        data, _ = apply_obj_shim(data, ctx.obj_nodes)

    out_fd = _new_out_fd()
    r_fd, w_fd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    ctx.libc_fflush(None)
    pid = os.fork()
    if pid == 0:
        os.close(r_fd)
        _child_main(ctx, data, w_fd, out_fd)
    os.close(w_fd)
    return {"id": case_id, "pid": pid, "r_fd": r_fd, "out_fd": out_fd,
            "deadline": time.monotonic() + ctx.timeout}


def run_case(ctx, case_id, xml):
    return finish_case(ctx, start_case(ctx, case_id, xml))


def finish_case(ctx, h):
    """Wait for a worker (up to its deadline) and build the output record."""
    case_id, pid, r_fd, out_fd, deadline = h["id"], h["pid"], h["r_fd"], h["out_fd"], h["deadline"]
    buf = b""
    timed_out = False
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                timed_out = True
                break
            rl, _, _ = select.select([r_fd], [], [], left)
            if not rl:
                timed_out = True
                break
            chunk = os.read(r_fd, 65536)
            if not chunk:
                break
            buf += chunk
    finally:
        os.close(r_fd)
    if timed_out:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _, status = os.waitpid(pid, 0)

    size = os.fstat(out_fd).st_size
    captured = os.pread(out_fd, size, 0) if size else b""
    os.close(out_fd)

    msgs = {}
    for line in buf.decode("utf-8", "replace").splitlines():
        try:
            m = json.loads(line)
        except ValueError:
            continue
        msgs[m.get("phase")] = m

    rec = {"id": case_id}
    load = msgs.get("load")
    crashed = False
    if load is not None:
        rec["loads"] = load["loads"]
        rec["error"] = load.get("error")
    elif "setup" in msgs:
        rec["loads"] = None
        rec["error"] = msgs["setup"]["error"]
    elif timed_out:
        rec["loads"] = None
        rec["error"] = "oracle: timed out after %gs while loading" % ctx.timeout
    else:
        crashed = True
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            try:
                signame = signal.Signals(sig).name
            except ValueError:
                signame = "signal %d" % sig
        else:
            signame = "exit status %d" % os.WEXITSTATUS(status)
        rec["loads"] = False
        rec["error"] = "oracle: BT.CPP process crashed while loading (%s)" % signame

    if ctx.family:
        rec["family"] = error_family(rec["loads"], rec["error"], crashed)
    if captured:
        rec["warnings"] = captured.decode("utf-8", "replace")
    if crashed:
        rec["crashed"] = True
    if timed_out:
        rec["timed_out"] = True
    if ctx.tick:
        tk = msgs.get("tick")
        if tk is not None:
            rec["tick"] = tk["tick"]
            rec["tick_error"] = tk["tick_error"]
        elif rec["loads"] and timed_out:
            rec["tick"] = "TIMEOUT"
            rec["tick_error"] = None
        elif rec["loads"]:
            # loaded, then died while ticking
            rec["crashed"] = True
            rec["tick"] = "CRASHED"
            sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
            rec["tick_error"] = "oracle: process died while ticking (%s)" % (
                signal.Signals(sig).name if sig else "exit status %d" % os.WEXITSTATUS(status))
        else:
            rec["tick"] = None
            rec["tick_error"] = None
    return rec


def make_context(library=DEFAULT_LIBRARY, tick=False, timeout=10.0, shim=True,
                 stack_mb=2.0, family=False):
    import behaviortreepy  # warm the parent: children inherit the loaded module
    ctx = Ctx()
    ctx.bt = behaviortreepy
    ctx.actions, ctx.conditions, ctx.obj_nodes = load_library(library)
    ctx.tick = tick
    ctx.timeout = float(timeout)
    ctx.shim = shim
    ctx.stack_bytes = max(int(stack_mb * 1024 * 1024), 65536)
    ctx.family = family
    ctx.libc_fflush = _make_libc_fflush()
    return ctx


def iter_cases(args, bad):
    if args.files:
        for path in args.files:
            try:
                with open(path, "rb") as f:
                    yield path, f.read()
            except OSError as e:
                bad.append(path)
                yield path, OSError("oracle: cannot read %s: %s" % (path, e.strerror or e))
        return
    for lineno, line in enumerate(sys.stdin, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            cid = obj.get("id", "line-%d" % lineno)
            xml = obj["xml"]
            if not isinstance(xml, str):
                raise TypeError("xml is not a string")
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            bad.append(lineno)
            yield "line-%d" % lineno, ValueError("oracle: bad input line %d: %s" % (lineno, e))
            continue
        yield cid, xml


def main(argv=None):
    ap = argparse.ArgumentParser(description="BehaviorTree.CPP 4.8.2 load oracle")
    ap.add_argument("--library", default=DEFAULT_LIBRARY,
                    help="primitive library JSON (default: data/primitives/pal_v1.json)")
    ap.add_argument("--tick", action="store_true", help="tick loaded trees until they finish")
    ap.add_argument("--timeout", type=float, default=10.0, help="per case, seconds (default 10)")
    ap.add_argument("--no-shim", dest="shim", action="store_false", help="disable the obj port shim")
    ap.add_argument("--stack-mb", type=float, default=2.0, help="worker stack in MB (default 2)")
    ap.add_argument("--family", action="store_true", help="add the error family of a load failure")
    ap.add_argument("--jobs", "-j", type=int, default=min(os.cpu_count() or 1, 8),
                    help="workers running at once (default: CPUs, at most 8); output order is the input order")
    ap.add_argument("files", nargs="*", metavar="FILE")
    args = ap.parse_args(argv)

    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # quiet exit when piped into head
    ctx = make_context(args.library, args.tick, args.timeout, args.shim, args.stack_mb, args.family)
    bad = []
    out = sys.stdout
    jobs = max(1, args.jobs)
    pending = collections.deque()  # handles or finished records, in input order

    def flush_one():
        item = pending.popleft()
        rec = finish_case(ctx, item) if "pid" in item else item
        out.write(json.dumps(rec) + "\n")
        out.flush()

    for cid, xml in iter_cases(args, bad):
        if isinstance(xml, Exception):
            rec = {"id": cid, "loads": None, "error": str(xml)}
            if ctx.family:
                rec["family"] = None
            pending.append(rec)
        else:
            while sum(1 for p in pending if "pid" in p) >= jobs:
                flush_one()
            pending.append(start_case(ctx, cid, xml))
        while pending and "pid" not in pending[0]:
            flush_one()
    while pending:
        flush_one()
    return 2 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
