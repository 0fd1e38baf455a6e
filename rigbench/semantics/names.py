"""Bone-name normalisation: one raw bone name -> (words, side, index).

Rigs name the same bone many ways: ``mixamorig:LeftForeArm``,
``J_Bip_L_LowerArm``, ``Bip01 L Forearm``, ``DEF-forearm.L.001``,
``lowerarm_l``, ``左ひじ``. ``normalize_name`` strips namespaces, paths and
convention prefixes, translates Japanese (MMD) terms into English words,
splits camelCase and separators into lowercase words, and pulls out the
side marker and the trailing number, so that the alias tables and keyword
rules (``labels.py``) and category inference compare like with like.
``alias_table`` reads the per-convention tables in ``manifests/aliases``.
"""

from __future__ import annotations

import csv
import re
import unicodedata
from dataclasses import dataclass
from functools import cache, lru_cache

from ..errors import RigbenchError
from ..resources import manifest_path

__all__ = ["AliasTable", "NormalizedName", "alias_table", "normalize_name", "split_words"]

# Japanese (MMD / PMX) terms -> English words, matched longest first. The
# English words are chosen so that the keyword rules give the MMD meaning:
# MMD's 足 is the thigh (not Mixamo's "Leg", the shin), ひじ the elbow.
_JAPANESE = {
    "全ての親": " root ", "センター": " center ", "グルーブ": " groove ", "操作中心": " root ",
    "上半身": " upper body ", "下半身": " lower body ", "腰": " waist ",
    "首": " neck ", "頭": " head ", "両目": " eyes ", "目": " eye ", "眉": " brow ",
    "舌": " tongue ", "あご": " jaw ", "顎": " jaw ", "歯": " teeth ",
    "肩": " shoulder ", "腕捩": " upper arm twist ", "手捩": " forearm twist ", "腕": " arm ",
    "ひじ": " elbow ", "肘": " elbow ", "手首": " wrist ", "手のひら": " palm ", "手": " hand ",
    "親指": " thumb ", "人差指": " index ", "人指": " index ", "中指": " middle finger ",
    "薬指": " ring finger ", "小指": " little finger ",
    "足首": " ankle ", "つま先": " toe ", "足先": " toe ", "ひざ": " knee ", "膝": " knee ", "足": " thigh ",
    "アホ毛": " ahoge ", "三つ編み": " braid ", "前髪": " front hair ", "後髪": " back hair ",
    "後ろ髪": " back hair ", "横髪": " side hair ", "もみあげ": " side hair ", "髪": " hair ",
    "スカート": " skirt ", "袖": " sleeve ", "リボン": " ribbon ", "マント": " cape ", "ネクタイ": " necktie ",
    "尻尾": " tail ", "しっぽ": " tail ", "尾": " tail ", "耳": " ear ", "角": " horn ",
    "翼": " wing ", "羽": " wing ", "胸": " breast ", "乳": " breast ", "ダミー": " dummy ",
    "先": " end ",
}
_JAPANESE_RE = re.compile("|".join(sorted(map(re.escape, _JAPANESE), key=len, reverse=True)))

# Convention prefixes, each tagged with its convention family so that a
# lookup can prefer that convention's table (Rigify's "spine" is the pelvis,
# Mixamo's the lower spine). Only stripped when something follows them.
_PREFIXES = (
    (re.compile(r"^mixamorig\d*[_:]?", re.I), "mixamo"),
    (re.compile(r"^j_(bip|sec|adj)_([clr]_)?", re.I), "vroid"),
    (re.compile(r"^(def|org|mch)[-_]", re.I), "rigify"),
    (re.compile(r"^bip0*1[ _]", re.I), "biped"),
    (re.compile(r"^valvebiped\.bip01_", re.I), "biped"),
    (re.compile(r"^cc_base_", re.I), "cc"),
    (re.compile(r"^character\d*_", re.I), "hik"),
)
_MIXAMO_NS = re.compile(r"mixamorig(\d*):", re.I)  # "mixamorig1:" is a prefix, not a namespace to drop
_VROID_SIDE = re.compile(r"^j_(?:bip|sec|adj)_([clr])_", re.I)
_SPLIT = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+|[^\W\d_]+")
_SIDES = {"l": "left", "left": "left", "lf": "left", "gauche": "left",
          "r": "right", "right": "right", "rt": "right", "droite": "right", "droit": "right"}
_END = {"end", "nub", "tip"}

# Words that lowercase compounds ("upperarm", "toebase", "lefthand") are
# split into; a compound splits only into two known words.
VOCAB = frozenset(
    """upper lower up low down fore front back hind rear mid middle top bottom side inner outer
    arm leg hand foot feet toe toes base ball finger thumb index ring pinky little palm fist wrist
    elbow knee shin calf thigh ankle heel shoulder clavicle collar neck head spine chest body hips
    pelvis waist hip torso abdomen belly root tail hair skirt sleeve cape cloak ribbon coat wing
    ear horn eye brow jaw mouth nose lip teeth tongue twist roll pony braid bang strand bust breast
    proximal intermediate distal metacarpal chain link joint bone track wheel""".split()
)


@dataclass(frozen=True)
class NormalizedName:
    """A bone name taken apart.

    words:  lowercase words with side markers, numbers and end markers removed
    side:   "left", "right" or None
    index:  the trailing number (``.001``, ``_01``, ``Spine2``), or None
    digits: every number in the name, in order, as written ("01", "2")
    family: convention family of a recognised prefix ("mixamo", "vroid",
            "rigify", "biped", ...), or None
    is_end: the name marks a chain's end joint (``_end``, ``Nub``, ``先``)
    """

    raw: str
    words: tuple[str, ...]
    side: str | None
    index: int | None
    digits: tuple[str, ...]
    family: str | None
    is_end: bool

    @property
    def base(self) -> str:
        """The words joined without separators: ``"upperarm"``."""
        return "".join(self.words)

    @property
    def key(self) -> str:
        """``base`` plus the digits as written (Biped's Finger0 vs Finger01)."""
        return self.base + "".join(self.digits)


def _split_compound(word: str) -> list[str]:
    if word in VOCAB or len(word) < 5:
        return [word]
    for side in ("left", "right"):
        if word.startswith(side) and len(word) > len(side):
            return [side, *_split_compound(word[len(side):])]
    for i in range(2, len(word) - 1):
        if word[:i] in VOCAB and word[i:] in VOCAB:
            return [word[:i], word[i:]]
    return [word]


def _unaccent(c: str) -> str:
    return "".join(d for d in unicodedata.normalize("NFKD", c) if not unicodedata.combining(d))


def split_words(text: str) -> list[str]:
    """Lowercase words of ``text``: separators, camelCase, digits and compounds split."""
    out: list[str] = []
    for piece in _SPLIT.findall(text):
        out.extend(_split_compound(piece.lower()) if not piece.isdigit() else [piece])
    return out


@lru_cache(maxsize=1 << 16)  # rigs repeat names ("Bone.001", "mixamorig:Hips") across assets
def normalize_name(name: str) -> NormalizedName:
    """Take a raw bone name apart; see ``NormalizedName``. Never raises."""
    text = unicodedata.normalize("NFKC", str(name)).strip()
    # Latin accents off (French "tête"), so that words split on letters only.
    if not text.isascii():  # (ASCII names, nearly all, have no accents to take off)
        text = "".join(_unaccent(c) if "\u00c0" <= c <= "\u024f" else c for c in text)
    # Paths (USD "Hips/Torso"), Blender "Armature|Bone", namespaces "ns:bone".
    text = re.split(r"[/|:\\]", _MIXAMO_NS.sub(r"mixamorig\1_", text))[-1] or text
    side = None
    vroid = _VROID_SIDE.match(text)
    if vroid and vroid.group(1).lower() in "lr":
        side = _SIDES[vroid.group(1).lower()]
    family = None
    for pattern, fam in _PREFIXES:
        m = pattern.match(text)
        if m and m.end() < len(text):
            text, family = text[m.end():], fam
            break
    if "左" in text or "右" in text:
        side = "left" if "左" in text else "right"
        text = text.replace("左", " ").replace("右", " ")
    text = _JAPANESE_RE.sub(lambda m: _JAPANESE[m.group(0)], text)
    words = split_words(text)
    is_end = False
    while words and words[-1] in _END:
        is_end = True
        words.pop()
    kept: list[str] = []
    digits: list[str] = []
    for w in words:
        if w in _SIDES:
            side = side or _SIDES[w]
        elif w.isdigit():
            digits.append(w)
        else:
            kept.append(w)
    if kept and kept[-1] in _END:
        is_end = True
        kept.pop()
    index = int(digits[-1]) if digits else None
    return NormalizedName(str(name), tuple(kept), side, index, tuple(digits), family, is_end)


@dataclass(frozen=True)
class AliasTable:
    """Bone-name alias tables of every convention, keyed by normalised name.

    exact:  (family, key) -> class, for names with a convention prefix
    keys:   key -> class over all conventions (keys two tables disagree on are left out)
    bases:  base (no digits) -> class, same rule
    rows:   the tables' rows as read: (name, class, side, convention)
    """

    exact: dict[tuple[str | None, str], str]
    keys: dict[str, str]
    bases: dict[str, str]
    rows: tuple[tuple[str, str, str, str], ...]

    def lookup(self, n: NormalizedName) -> tuple[str | None, bool]:
        """(class, exact): exact is False when only the name without its number matched."""
        if n.family is not None:
            for key in (n.key, n.base):
                if (n.family, key) in self.exact:
                    return self.exact[(n.family, key)], key == n.key
        if n.key in self.keys:
            return self.keys[n.key], True
        if n.base in self.bases:
            return self.bases[n.base], not n.digits
        return None, False


_AMBIGUOUS = "?"


@cache
def alias_table() -> AliasTable:
    """Read every ``manifests/aliases/*.csv`` (columns name, class, side, convention)."""
    folder = manifest_path("aliases")
    rows: list[tuple[str, str, str, str]] = []
    for path in sorted(folder.glob("*.csv")):
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"name", "class", "side", "convention"} <= set(reader.fieldnames):
                raise RigbenchError(f"{path}: alias table needs columns name,class,side,convention")
            rows.extend((r["name"], r["class"], r["side"], r["convention"]) for r in reader)
    exact: dict[tuple[str | None, str], str] = {}
    keys: dict[str, str] = {}
    bases: dict[str, str] = {}
    # Unprefixed names first: a prefixed convention's reading of a bare name
    # (Rigify's DEF-spine is the pelvis) must not override or blur theirs.
    normalized = [(normalize_name(name), cls) for name, cls, _, _ in rows]
    for pass_prefixed in (False, True):
        taken = set(keys), set(bases)
        for n, cls in normalized:
            if (n.family is not None) != pass_prefixed:
                continue
            if n.family is not None:
                exact.setdefault((n.family, n.key), cls)
                if not n.digits:
                    exact.setdefault((n.family, n.base), cls)
            for table, key, old in ((keys, n.key, taken[0]), (bases, n.base, taken[1])):
                if not key or key in old:
                    continue
                table[key] = _AMBIGUOUS if table.get(key, cls) != cls else cls
    keys = {k: v for k, v in keys.items() if v != _AMBIGUOUS}
    bases = {k: v for k, v in bases.items() if v != _AMBIGUOUS}
    return AliasTable(exact, keys, bases, tuple(rows))
