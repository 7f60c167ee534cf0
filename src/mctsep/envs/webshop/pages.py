"""WebShop's pages as plain data, and their text exactly as WebShop's text env shows it.

WebShop's text env (``web_agent_site/envs/web_agent_text_env.py``) renders each page from a
Jinja template (``web_agent_site/templates/*.html``) through Flask, parses the HTML with
BeautifulSoup and reads off (a) the observation: the visible text nodes, stripped and joined
with `` [SEP] `` (``observation_mode="text"``) or tagged ``[button] ... [button_]`` /
``[clicked button] ...`` one a line (``"text_rich"``), and (b) the clickables: every ``.btn``
button and ``.product-link`` (their text lower-cased) and every radio input's value.

We render straight from the page state instead, with no Flask, Jinja or BeautifulSoup. Why: a
search tree visits tens of thousands of states, and a state here must be cheap, immutable data
that a snapshot holds exactly (``PageState``); a web server plus an HTML parse per step would
cost milliseconds and a session object that cannot be snapshotted. Each ``_<page>_nodes``
function below lists, in document order, the text nodes the template produces, each tagged
with what WebShop's converter looks at (its parent is a button, a label, a product link, or
other) and put through BeautifulSoup's one whitespace rule (``_node``: a node of ASCII
whitespace only becomes ``"\\n"``, which the converter drops, if it holds a newline, else
``" "``, which strips to an empty segment; ``<pre>`` keeps its whitespace). Escaping is the
identity round trip (Jinja's autoescape, then the parser's unescape), so values appear as is.

Fidelity was checked against the real thing: a one-off harness rendered the WebShop templates
with Flask and Jinja, converted them with the text env's own ``convert_html_to_text`` /
``get_available_actions`` code under BeautifulSoup, drove it with ``SimServer.receive``'s own
dispatch, and compared observations (both modes), clickables, rewards and done flags with this
package over 4819 states of 263 random episodes on the real products (search, results pages
0-6, item pages with options chosen, all four sub-pages, done pages; records with empty,
whitespace and HTML-special values and made-up reviews mixed in); all were equal.
tests/envs/webshop/test_pages.py pins hand-checked renderings so any drift shows.

Template version: the ones WebShop's text env was written against (item and sub-pages with a
``< Prev`` button, results headed ``Page 1 (Total results: 50)``, as in the paper's and ReAct's
transcripts). A later revision of WebShop's templates (``Current Query``, ``< Back to Results``)
breaks the text env's ``< prev`` handling and is not what agents were evaluated on.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

SEARCH = "search"
RESULTS = "results"
ITEM = "item"
SUB = "item_sub"
DONE = "done"
SUB_PAGES = ("Description", "Features", "Reviews", "Attributes")  # engine.ACTION_TO_TEMPLATE
PRODUCT_WINDOW = 10  # results per page

END_BUTTON = "Buy Now"
NEXT_PAGE = "Next >"
PREV_PAGE = "< Prev"
BACK_TO_SEARCH = "Back to Search"
SEARCH_BUTTON = "Search"

BASE_URL = "http://127.0.0.1:3000"  # WebAgentTextEnv.base_url (only ever read, never served)
ASCII_SPACES = "\x20\x0a\x09\x0c\x0d"  # BeautifulSoup's whitespace set

Mode = Literal["text", "text_rich"]
Role = Literal["text", "button", "label", "link"]
OBSERVATION_MODES: tuple[str, ...] = ("text", "text_rich")


@dataclass(frozen=True, slots=True)
class PageState:
    """WebShop's browser page plus the session fields it is rendered from, as immutable data.

    ``kind``: SEARCH, RESULTS, ITEM, SUB (``sub_page`` one of ``SUB_PAGES``) or DONE.
    ``keywords``: the last search, split on spaces (WebShop's ``session["keywords"]``);
    ``page``: its results page; ``results``: every ASIN it returned, in rank order (WebShop
    re-runs the same deterministic search on each page turn; keeping the list is equivalent);
    ``asin``: the product shown; ``options``: the chosen options as (name, value) pairs in the
    order first chosen (``session["options"]``); ``visited``: ASINs opened since the last
    "Back to Search" (``session["asins"]``); ``reward``: the purchase's score on DONE.
    """

    kind: str = SEARCH
    keywords: tuple[str, ...] | None = None
    page: int | None = None
    results: tuple[str, ...] = field(default=(), repr=False)
    asin: str | None = None
    options: tuple[tuple[str, str], ...] = ()
    sub_page: str | None = None
    visited: frozenset[str] = frozenset()
    reward: float | None = None

    def options_dict(self) -> dict[str, str]:
        return dict(self.options)

    def with_option(self, name: str, value: str) -> tuple[tuple[str, str], ...]:
        """``options`` after ``session["options"][name] = value`` (a dict keeps first order)."""
        chosen = self.options_dict()
        chosen[name] = value
        return tuple(chosen.items())


@dataclass(frozen=True, slots=True)
class Clickable:
    """What a click text points at: a button, a product link (``asin``) or an option radio
    (``name``: its option group)."""

    kind: Literal["button", "link", "option"]
    target: str = ""


@dataclass(frozen=True, slots=True)
class View:
    """What a page is rendered with besides its state: the instruction, the products, whether
    item pages show WebShop's optional Attributes button, and the session id in the URL."""

    instruction_text: str
    products: Mapping[str, Mapping[str, Any]]
    show_attrs: bool = False
    session_id: str = "0"


Node = tuple[str, Role]


def _node(raw: Any, role: Role = "text", pre: bool = False) -> Node | None:
    """One text node as BeautifulSoup gives it to the converter, or None when there is none
    (an empty value, or whitespace with a newline, which the converter skips as ``"\\n"``)."""
    text = raw if isinstance(raw, str) else _jinja_str(raw)
    if not text:
        return None
    if not pre and all(c in ASCII_SPACES for c in text):
        text = "\n" if "\n" in text else " "
    if text == "\n":
        return None
    return text, role


def _jinja_str(value: Any) -> str:
    """``{{ value }}``: Jinja prints ``str(value)`` (None as "None")."""
    return str(value)


def _instruction_nodes(view: View, label: str) -> list[Node | None]:
    return [_node(label), _node(view.instruction_text)]


def _search_nodes(state: PageState, view: View) -> list[Node | None]:
    return [_node("WebShop"), *_instruction_nodes(view, "Instruction: "),
            _node(SEARCH_BUTTON, "button")]


def _results_nodes(state: PageState, view: View) -> list[Node | None]:
    page = state.page or 0
    nodes = [*_instruction_nodes(view, "Instruction:"), _node(BACK_TO_SEARCH, "button"),
             _node(f"Page {page} (Total results: {len(state.results)})")]
    if page > 1:
        nodes.append(_node(PREV_PAGE, "button"))
    nodes.append(_node(NEXT_PAGE, "button"))
    for asin in page_asins(state):
        item = view.products[asin]
        nodes += [_node(item["asin"], "link"), _node(item["Title"]), _node(item["Price"])]
    return nodes


def _item_nodes(state: PageState, view: View) -> list[Node | None]:
    product = view.products[state.asin or ""]
    nodes = [*_instruction_nodes(view, "Instruction:"), _node(BACK_TO_SEARCH, "button"),
             _node(PREV_PAGE, "button")]
    for option_name, option_contents in product["options"].items():
        nodes.append(_node(option_name))
        nodes += [_node(value, "label") for value in option_contents]
    nodes += [_node(product["Title"]), _node(f"Price: {product['Price']}"),
              _node(f"Rating: {_jinja_str(product['Rating'])}")]
    buttons = ["Description", "Features", "Reviews"] + (["Attributes"] if view.show_attrs else [])
    nodes += [_node(b, "button") for b in buttons]
    nodes.append(_node(END_BUTTON, "button"))
    return nodes


def _field(record: Mapping[str, Any], key: str) -> Any:
    """``{{ record.key }}`` on a dict: a missing key is Jinja's undefined, printed as ''."""
    return record.get(key, "")


def _sub_nodes(state: PageState, view: View) -> list[Node | None]:
    product = view.products[state.asin or ""]
    nodes = [*_instruction_nodes(view, "Instruction:"), _node(BACK_TO_SEARCH, "button"),
             _node(PREV_PAGE, "button")]
    sub = state.sub_page
    if sub == "Description":
        nodes.append(_node(product["Description"]))
    elif sub == "Features":
        nodes += [_node(f" {_jinja_str(bp)}") for bp in product["BulletPoints"]]
    elif sub == "Reviews":
        for review in product["Reviews"]:
            nodes += [_node(f'"{_jinja_str(_field(review, "title"))}"'),
                      _node(_field(review, "score")), _node(_field(review, "body"))]
    elif sub == "Attributes":
        nodes += [_node(f" {_jinja_str(a)}") for a in product["Attributes"]]
        nodes += [_node(product["category"]), _node(product["query"]),
                  _node(product["product_category"])]
    return nodes


def tojson(value: Any) -> str:
    """Flask's ``tojson`` filter: sorted keys, ASCII escapes, then HTML-safe escapes."""
    out = json.dumps(value, sort_keys=True, ensure_ascii=True)
    return (out.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("'", "\\u0027"))


def _done_nodes(state: PageState, view: View) -> list[Node | None]:
    # The text env passes only reward, asin and options to the done template; every other
    # field is None ("None" where printed, '' where an attribute of None is printed).
    none = "None"
    nodes = [_node("Thank you for shopping with us!"), _node("Your code: "),
             _node(none, pre=True), _node(" (Paste it in your MTurk interface.)"),
             _node("Purchased"), _node("asin"), _node(state.asin or "", pre=True),
             _node("options"), _node(tojson(state.options_dict()), pre=True)]
    for label in ("attrs", "category", "query", "product category"):
        nodes += [_node(label), _node(none, pre=True)]
    nodes.append(_node("Target"))
    for label in ("asin", "options", "attrs", "price upper", "instuction text", "category",
                  "product category", "query"):
        nodes.append(_node(label))  # goal.<field> of None prints ''
    nodes += [_node("Goal "), _node(none, pre=True), _node("Reward"),
              _node("Your score (min 0.0, max 1.0)"), _node(state.reward, pre=True),
              _node("Reward Details "), _node(none, pre=True)]
    return nodes


_PAGES = {SEARCH: _search_nodes, RESULTS: _results_nodes, ITEM: _item_nodes, SUB: _sub_nodes,
          DONE: _done_nodes}


def nodes(state: PageState, view: View) -> list[Node]:
    """The page's visible text nodes in document order, each with its converter role."""
    return [n for n in _PAGES[state.kind](state, view) if n is not None]


def page_asins(state: PageState) -> tuple[str, ...]:
    """``get_product_per_page``: the results shown on ``state.page`` (a Python slice, so page 0,
    which WebShop can reach, shows the empty ``results[-10:0]``)."""
    page = state.page or 0
    return state.results[(page - 1) * PRODUCT_WINDOW : page * PRODUCT_WINDOW]


def url(state: PageState, view: View) -> str:
    """The browser URL WebShop's server returns for the page (the text env reads the page name
    and, in text_rich mode, the chosen options out of it)."""
    s = view.session_id
    keywords = "+".join(state.keywords or ())
    options = state.options_dict()
    if state.kind == SEARCH:
        return f"{BASE_URL}/{s}"
    if state.kind == RESULTS:
        return f"{BASE_URL}/search_results/{s}/{keywords}/{state.page}"
    if state.kind == ITEM:
        return (f"{BASE_URL}/item_page/{s}/{state.asin}/{keywords}/{state.page}/"
                f"{json.dumps(options)}")
    if state.kind == SUB:
        return (f"{BASE_URL}/item_sub_page/{s}/{state.asin}/{keywords}/{state.page}/"
                f"{state.sub_page}/{options}")
    return f"{BASE_URL}/done/{s}/{state.asin}/{options}"


def page_name(page_url: str) -> str:
    """``SimServer.get_page_name``: the first page name found anywhere in the URL."""
    for name in ("search_results", "item_page", "item_sub_page", "done"):
        if name in page_url:
            return name
    return ""


def render(state: PageState, view: View, mode: Mode = "text") -> str:
    """The observation WebShop's text env returns for this page in ``mode``."""
    page_nodes = nodes(state, view)
    if mode == "text":
        return " [SEP] ".join(text.strip() for text, _ in page_nodes)
    if mode != "text_rich":
        raise ValueError(f"observation mode {mode!r} is not one of {OBSERVATION_MODES}")
    page_url = url(state, view)
    observation = ""
    for text, role in page_nodes:
        if role == "button":
            processed = f"[button] {text} [button_]"
        elif role == "label":
            if f'"{text}"' in page_url:
                processed = f"  [clicked button] {text} [clicked button_]"
                observation = f"You have clicked {text}.\n" + observation
            else:
                processed = f"  [button] {text} [button_]"
        elif role == "link":
            if text in state.visited:
                processed = f"\n[clicked button] {text} [clicked button_]"
            else:
                processed = f"\n[button] {text} [button_]"
        else:
            processed = text
        observation += processed + "\n"
    return observation


def has_search_bar(state: PageState) -> bool:
    """Only the search page has WebShop's search input."""
    return state.kind == SEARCH


def clickables(state: PageState, view: View) -> dict[str, Clickable]:
    """``get_available_actions``'s ``text_to_clickable``: lower-cased button and product-link
    texts in page order, then option values; a repeated text keeps its first place and points
    at its last element (a dict built in that order)."""
    out: dict[str, Clickable] = {}
    page_nodes = nodes(state, view)
    for text, role in page_nodes:
        if role == "button":
            out[text.lower()] = Clickable("button", text)
    for text, role in page_nodes:
        if role == "link":
            out[text.lower()] = Clickable("link", text)
    if state.kind == ITEM:
        product = view.products[state.asin or ""]
        for option_name, values in product["options"].items():
            for value in values:
                out[str(value)] = Clickable("option", option_name)
    return out
