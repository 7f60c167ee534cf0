"""WebShop's search engine: Lucene's analysis, norms and BM25, on hand-checked strings and on the
real 1000 documents.

Where an expected value says "Lucene", it was read off pyserini 0.22 (Anserini 0.22, Lucene 9.5)
running on WebShop's shipped index: its analyzer's output, its index statistics and its hits.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mctsep.envs.webshop.layout import DOCUMENTS
from mctsep.envs.webshop.search import (
    K1,
    STOP_WORDS,
    B,
    SearchEngine,
    analyze,
    byte4_to_int,
    int_to_byte4,
    porter_stem,
    tokenize,
)

# -- analysis ----------------------------------------------------------------------------------


def test_stop_words_are_lucenes_33():
    assert len(STOP_WORDS) == 33
    assert {"the", "a", "and", "for", "with", "will", "their", "such"} <= STOP_WORDS
    assert not {"i", "you", "me", "under", "dollars", "what"} & STOP_WORDS


def test_stop_words_dropped_and_porter_stems():
    assert analyze("running shoes") == ["run", "shoe"]
    assert analyze("The Shoes are for the men and the women") == ["shoe", "men", "women"]
    assert analyze("i need gluten free snacks, and price lower than 50.00 dollars") == [
        "i", "need", "gluten", "free", "snack", "price", "lower", "than", "50.00", "dollar",
    ]  # fmt: skip


def test_possessives_are_cut_before_lower_casing():
    assert analyze("men's") == ["men"]
    assert analyze("MEN'S") == ["men"]
    assert analyze("women\u2019s kids\u2019 boys\uff07s") == ["women", "kid", "boi"]
    assert analyze("it's") == []  # "it" after the cut: a stop word
    assert analyze("don't") == ["don't"]  # not a possessive: kept whole


def test_single_chars_and_digits_kept():
    assert analyze("t-shirt size 8 x 10 a b") == ["t", "shirt", "size", "8", "x", "10", "b"]
    assert analyze("XS xs us ds") == ["xs", "xs", "us", "ds"]  # Lucene: 1-2 char words unstemmed


def test_tokenizer_follows_uax29_like_standard_tokenizer():
    # Lucene's own TestStandardAnalyzer cases
    assert tokenize("1.2_1..2") == ["1.2_1", "2"]
    assert tokenize("A.B_A..B") == ["A.B_A", "B"]
    assert tokenize("1,2_1,,2") == ["1,2_1", "2"]
    assert tokenize("C_A.:B") == ["C_A", "B"]
    assert tokenize("3_1,.2") == ["3_1", "2"]
    assert tokenize("David has 5000 bones") == ["David", "has", "5000", "bones"]
    assert tokenize("仮名遣い カタカナ") == ["仮", "名", "遣", "い", "カタカナ"]
    assert tokenize("poo💩poo 💩中國💩") == ["poo", "💩", "poo", "💩", "中", "國", "💩"]
    assert tokenize("👩\u200d❤️\u200d👩 🇺🇸🇺🇸 #️⃣ #\ufe0e") == ["👩\u200d❤️\u200d👩", "🇺🇸", "🇺🇸", "#️⃣"]
    # WebShop text, as Lucene 9.5 splits it: ':' and '.' join letters, ',' and '.' digits
    assert tokenize("finish/frame description:solid 3.5-inch 1,000 e.g. x_y rock'n'roll") == [
        "finish", "frame", "description:solid", "3.5", "inch", "1,000", "e.g", "x_y", "rock'n'roll",
    ]  # fmt: skip
    assert analyze("❤️❤ ★ ® ° ™ love") == ["❤️", "❤", "★", "®", "™", "love"]


def test_long_tokens_are_cut_at_255():
    word = "a" * 300
    assert tokenize(f"x {word} y") == ["x", "a" * 255, "a" * 45, "y"]


def test_lower_casing_is_per_char_as_java():
    assert analyze("ΣΑΣ İstanbul CAFÉ") == ["σασ", "istanbul", "café"]  # no final sigma


def test_porter_is_lucenes_not_snowballs():
    # Lucene's PorterStemmer (Porter's C release 3); Snowball's "porter" gives u, technologi,
    # assembli, sensibli
    assert porter_stem("us") == "us"
    assert porter_stem("technology") == "technolog"
    assert porter_stem("assembly") == "assembl"
    assert porter_stem("sensibly") == "sensibl"
    assert porter_stem("biology") == "biologi"  # "bio" has no measure: the logi rule waits
    # the paper's step 1 examples
    cases = {
        "caresses": "caress", "ponies": "poni", "ties": "ti", "cats": "cat", "feed": "feed",
        "agreed": "agre", "disabled": "disabl", "matting": "mat", "mating": "mate",
        "meeting": "meet", "milling": "mill", "messing": "mess", "meetings": "meet",
        "happy": "happi", "sky": "sky", "relational": "relat", "hopeful": "hope",
    }  # fmt: skip
    assert {w: porter_stem(w) for w in cases} == cases


def test_queries_of_nothing_analyse_to_nothing():
    assert analyze("") == []
    assert analyze("the and of a an") == []
    assert analyze("!!! --- ... ,,, ///") == []


# -- norms ---------------------------------------------------------------------------------------


def test_norm_bytes_are_lucenes_smallfloat():
    assert [byte4_to_int(int_to_byte4(i)) for i in range(25)] == list(range(25))  # exact to 24
    assert byte4_to_int(int_to_byte4(41)) == 40
    assert byte4_to_int(int_to_byte4(100)) == 96
    assert byte4_to_int(int_to_byte4(255)) == 248
    assert int_to_byte4(2**31 - 1) == 255
    decoded = [byte4_to_int(b) for b in range(256)]
    assert decoded == sorted(decoded) and len(set(decoded)) == 256
    assert all(int_to_byte4(byte4_to_int(b)) == b for b in range(256))
    with pytest.raises(ValueError):
        int_to_byte4(-1)


# -- the engine on the real documents -------------------------------------------------------------


@pytest.fixture(scope="module")
def documents(webshop_data: Path) -> list[dict]:
    with (webshop_data / DOCUMENTS).open(encoding="utf-8") as lines:
        return [json.loads(line) for line in lines]


@pytest.fixture(scope="module")
def engine(webshop_data: Path) -> SearchEngine:
    return SearchEngine.from_documents(webshop_data / DOCUMENTS)


def test_ascii_fast_path_tokenizes_as_the_full_grammar(documents: list[dict]):
    from mctsep.envs.webshop.search import _scan

    for doc in documents[::4]:
        slow: list[str] = []
        _scan(doc["contents"], slow)
        assert tokenize(doc["contents"]) == slow, doc["id"]


def test_index_statistics_equal_lucenes(engine: SearchEngine):
    # IndexReader.stats() of the shipped index: 1000 docs, 107608 terms, 12074 distinct ones
    assert len(engine) == 1000 and engine.doc_count == 1000
    assert engine.sum_total_term_freq == 107_608
    assert len(engine._vocab) == 12_074
    assert engine.avg_length == np.float32(107.608)


def test_own_title_ranks_its_product_first(engine: SearchEngine, documents: list[dict]):
    for doc in documents[:12]:
        assert engine.search(doc["product"]["name"], k=1) == [doc["id"]], doc["product"]["name"]
    first = sum(engine.search(d["product"]["name"], k=1) == [d["id"]] for d in documents)
    assert first >= 990  # the rest are near-duplicate listings


def test_results_are_at_most_k_unique_and_deterministic(engine: SearchEngine, webshop_data: Path):
    query = "i want a pair of wireless bluetooth headphones with noise cancelling"
    for k in (1, 10, 50, 2000):
        hits = engine.search(query, k=k)
        assert len(hits) == min(k, len(engine._rank(query)[0]))
        assert len(set(hits)) == len(hits)
    assert len(engine.search(query)) == 50  # WebShop's SEARCH_RETURN_N
    again = SearchEngine.from_documents(webshop_data / DOCUMENTS)
    assert again.search(query) == engine.search(query) == engine.search(query)
    scores = [s for _, s in engine.search_scores(query, 50)]
    assert scores == sorted(scores, reverse=True)
    with pytest.raises(ValueError):
        engine.search(query, k=0)


def test_stop_words_empty_and_unknown_words(engine: SearchEngine):
    assert engine.search("") == []
    assert engine.search("the and of a with") == []
    assert engine.search("zzqqxv") == []
    assert engine.search("shoes zzqqxv the") == engine.search("shoes")
    assert engine.score("zzqqxv", engine.ids[0]) == 0.0


def test_matches_pyserini_hits(engine: SearchEngine):
    # pyserini's LuceneSearcher.search(q, k=10) on the shipped index (scores rounded to 1e-4)
    assert engine.search("running shoes for men", k=10) == [
        "B094RBNS2K", "B01JJR8GJG", "B09HH6P68W", "B08MFFGK5C", "B09QXF3V3X",
        "B09QRV4YLR", "B08HN55NGW", "B07S7HDC88", "B001J6NXFS", "B09RPRRNVP",
    ]  # fmt: skip
    scores = [round(s, 4) for _, s in engine.search_scores("running shoes for men", k=3)]
    assert scores == [6.8285, 6.1107, 4.9764]


def test_ties_go_to_the_lower_asin_as_in_anserini(engine: SearchEngine):
    hits = engine.search_scores("fire", k=10)
    assert [asin for asin, _ in hits] == [  # pyserini's order
        "B09PJ6QZWW", "B01MQH5VGR", "B08XXDGPKR", "B08MFFGK5C", "B08SFMB8YZ",
        "B08LKKSL8F", "B01A0L5FXA", "B073KYWX93", "B08GY1VWPH", "B089ZJ7H1N",
    ]  # fmt: skip
    assert hits[6][1] == hits[7][1]  # a tie, broken by ASIN, against file order:
    assert engine.ids.index("B073KYWX93") < engine.ids.index("B01A0L5FXA")
    for query in ("shirt", "gift", "women dress", "fire"):
        ranked = engine.search_scores(query, k=50)
        assert ranked == sorted(ranked, key=lambda hit: (-hit[1], hit[0]))


def test_bm25_score_equals_the_formula(engine: SearchEngine, documents: list[dict]):
    asin = documents[2]["id"]  # HSJWOSA Decorative Rustic Entryway Console Table, ...
    query = "decorative rustic entryway console table, a long sofa table"
    terms = analyze(query)
    assert terms == ["decor", "rustic", "entrywai", "consol", "tabl", "long", "sofa", "tabl"]
    n_docs = engine.doc_count
    avgdl = engine.sum_total_term_freq / n_docs
    dl = engine.norm_length(asin)
    assert (engine.doc_length(asin), dl) == (148, 144)  # the one-byte norm rounds it down
    expected = 0.0
    for term in set(terms):
        n = engine.doc_freq(term)
        f = engine.term_freq(asin, term)
        assert f > 0 and 0 < n < n_docs
        idf = math.log(1 + (n_docs - n + 0.5) / (n + 0.5))
        assert engine.idf(term) == pytest.approx(idf, rel=1e-7)
        boost = terms.count(term)  # "tabl" twice: Anserini boosts the clause by 2
        expected += boost * idf * f / (f + K1 * (1 - B + B * dl / avgdl))
    assert engine.score(query, asin) == pytest.approx(expected, rel=1e-6)


def test_a_repeated_query_term_counts_twice(engine: SearchEngine):
    asin = engine.search("console table", k=1)[0]
    once = engine.score("console table", asin)
    assert engine.score("console console table table", asin) == 2 * once  # exact in float


def test_exact_lengths_score_as_bm25s(webshop_data: Path, documents: list[dict]):
    """Without the lossy norms the scores are bm25s's (method="lucene"): an independent check."""
    import bm25s

    exact = SearchEngine.from_documents(webshop_data / DOCUMENTS, lossy_norms=False)
    retriever = bm25s.BM25(method="lucene", k1=K1, b=B)
    retriever.index([analyze(d["contents"]) for d in documents], show_progress=False)
    for query in ("reclaimed wood console table", "wireless headphones", "vegan protein bar"):
        ours = np.zeros(len(documents))
        for asin, score in exact.search_scores(query, k=len(documents)):
            ours[exact.ids.index(asin)] = score
        theirs = retriever.get_scores(analyze(query))
        np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-6)
