"""Page text exactly as WebShop's text env shows it: pinned renderings of real pages, and the
BeautifulSoup whitespace rules on made-up records (no data needed for those)."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.envs.webshop.engine import WebShopEnv
from mctsep.envs.webshop.goals import WebShopTasks
from mctsep.envs.webshop.pages import (
    DONE,
    ITEM,
    RESULTS,
    SUB,
    PageState,
    View,
    clickables,
    page_name,
    render,
    url,
)

SEP = " [SEP] "
INSTRUCTION = (
    'Find me double sided, machine washable decorative pillows with printing technology with '
    'size: 28" x 28", and price lower than 50.00 dollars'
)
QUERY = f"search[{INSTRUCTION.lower()}]"
PILLOW = ("Ambesonne Abstract Throw Pillow Cushion Cover, Geometric Composition with Different "
          'Colored Squares Striped Dotted Rhombus, Decorative Square Accent Pillow Case, 16" X '
          '16", Grey Purple')
RESULTS_1 = [
    ("B0743JKHBV", PILLOW, "$14.95"),
    ("B07XTK3P89", "Lunarable Oriental Storage Toy Bag Chair, Eastern Bohem Detail Ottoman Tile "
     "Work Inspired Flowers, Stuffed Animal Organizer Washable Bag, Small Size, Turquoise "
     "Marigold", "$39.99"),
    ("B08K7LDM7Q", "2 Pcs Cowhide Throw Pillow Covers Decorative Pillow Cases Farm Animal Brown "
     "Cow Hide Skin Print Pillow Case 18 X 18 Inch Velvet Square Cushion Cover for Sofa Bedroom",
     "$17.99"),
    ("B09P58VY9G", "Canvas Prints with Your Photos Framed Custom Canvas Prints Photo Prints "
     "Personalized Canvas Pictures Wall Art for Bedroom Living Room, Wedding Family Baby Pet",
     "$100.0"),
    ("B09N8SLFRJ", "Patio Furniture Set of 3 Rocking Bistro Set Wicker Patio Furniture Sets "
     "Rattan Chair with Glass Coffee Table for Porch Yard Backyard or Bistro", "$149.99"),
    ("B08QVDNJC7", "Valentine‘s Day Love Blue Throw Pillow Covers 18x18 for Home Decor- Love "
     "Heart Flower - Modern Linen Cushion Cover Square Home Pillowcase Love Theme Decorative "
     "Pillow Covers for Sofa Bed Chair Car", "$7.99"),
    ("B00SYVE3CI", 'EZM Deluxe Triple Monitor Mount Stand Free Standing with Grommet Mount Option '
     'Supports up to 3 28" (002-0020)', "$100.0"),
    ("B097TTL54K", "patient 7 Chakra Quotes Sign Poster Yoga Zen Meditation Wall Art Painting "
     "Canvas Print Motivational Spiritual Room Bathroom Bedroom Living Decor (16×24 inch)",
     "$18.99"),
    ("B09QRV4YLR", "SWEETSHOPZ Irish Dance Shape Background Active Running Walking Sneakers "
     "Shoes for Women Men Unisex Kids Adults Fashion Sports Black", "$100.0"),
    ("B08R5Z7S2K", "Estink File Cabinet, Grey Metal Moveable Hanging File Cabinet Nightstand "
     "Storage Cabinets with 5 Drawers Storage Filing Office Home Use,28 x 41 x 68.5 cm",
     "$100.0"),
]
RESULTS_2_ASINS = ["B07JMS4SL4", "B09H3N5P74", "B07PM8MJKZ", "B07T9LZKM7", "B07FVHPK5X",
                   "B07PDKXJSK", "B09Q5J5HKG", "B09L4WSCBS", "B09P57ZKGP", "B09PBPZ24Z"]
SIZES = ['16" x 16"', "18 x 18-inch", '20" x 20"', '24" x 24"', '26" x 16"', '26" x 26"',
         '28" x 28"', '36" x 16"', '36" x 36"', '40" x 40"']


@pytest.fixture(scope="module")
def task(webshop_data: Path):
    return WebShopTasks(webshop_data).tasks("test")[0]


@pytest.fixture()
def env(webshop_data: Path, task) -> WebShopEnv:
    env = WebShopEnv(data_path=webshop_data)
    env.reset(task)
    return env


def test_search_page(env: WebShopEnv, task, webshop_data: Path) -> None:
    assert env.observation() == SEP.join(["WebShop", "Instruction:", INSTRUCTION, "Search"])
    rich = WebShopEnv(data_path=webshop_data, observation_mode="text_rich")
    assert rich.reset(task) == f"WebShop\nInstruction: \n{INSTRUCTION}\n[button] Search [button_]\n"


def test_results_pages_1_and_2(env: WebShopEnv) -> None:
    page1 = env.step(QUERY).observation
    expected = ["Instruction:", INSTRUCTION, "Back to Search", "Page 1 (Total results: 50)",
                "Next >"]
    for asin, title, price in RESULTS_1:
        expected += [asin, title, price]
    assert page1 == SEP.join(expected)

    page2 = env.step("click[next >]").observation.split(SEP)
    assert page2[:6] == ["Instruction:", INSTRUCTION, "Back to Search",
                         "Page 2 (Total results: 50)", "< Prev", "Next >"]
    assert page2[6::3] == RESULTS_2_ASINS
    assert page2[7:10] == [
        "Xerox AltaLink B8055 A3 Mono Laser Multifunction Copier - 55ppm, "
        "Copy, Print, Scan, Email, Auto Duplex, Network, Single Pass Duplex Auto Doc Feeder, 2 "
        "Trays, High Capacity Tandem Tray", "$4299.99", "B09H3N5P74"]
    assert page2[-1] == "$22.99 to $25.99"  # a price range's tag
    assert env.actions()[:3] == ["click[back to search]", "click[< prev]", "click[next >]"]
    assert env.actions()[3:] == [f"click[{a.lower()}]" for a in RESULTS_2_ASINS]


def test_item_page_with_options(env: WebShopEnv, task, webshop_data: Path) -> None:
    env.step(QUERY)
    obs = env.step("click[b0743jkhbv]").observation
    assert obs == SEP.join(
        ["Instruction:", INSTRUCTION, "Back to Search", "< Prev", "size", *SIZES, PILLOW,
         "Price: $14.95", "Rating: N.A.", "Description", "Features", "Reviews", "Buy Now"])
    assert env.actions() == ["click[back to search]", "click[< prev]", "click[description]",
                             "click[features]", "click[reviews]", "click[buy now]",
                             *(f"click[{s}]" for s in SIZES)]


def test_text_rich_marks_chosen_options_and_visited_products(webshop_data: Path) -> None:
    tasks = WebShopTasks(webshop_data).tasks("test")
    env = WebShopEnv(data_path=webshop_data, observation_mode="text_rich")
    env.reset(tasks[1])  # shorts: color black, size 3x-large
    env.step(f"search[{tasks[1].goal.lower()}]")
    env.step("click[b09qcp4579]")
    env.step("click[black]")
    obs = env.step("click[3x-large]").observation
    assert obs.startswith("You have clicked 3x-large.\nYou have clicked black.\nInstruction:\n")
    assert "\ncolor\n  [clicked button] black [clicked button_]\n  [button] blue [button_]\n" in obs
    assert "  [clicked button] 3x-large [clicked button_]\n" in obs
    assert obs.endswith("[button] Reviews [button_]\n[button] Buy Now [button_]\n")
    results = env.step("click[< prev]").observation
    assert "\n\n[clicked button] B09QCP4579 [clicked button_]\n" in results
    assert "\n\n[button] B09QCVCYVY [button_]\n" in results
    # WebShop's quirk, kept: a chosen value with a quote never shows as clicked (its URL holds
    # the JSON-escaped value)
    env.reset(tasks[0])
    env.step(QUERY)
    env.step("click[b0743jkhbv]")
    assert "clicked" not in env.step('click[28" x 28"]').observation


def test_description_and_features_pages(env: WebShopEnv) -> None:
    env.step(QUERY)
    env.step("click[b0743jkhbv]")
    desc = env.step("click[description]").observation.split(SEP)
    assert desc[:4] == ["Instruction:", INSTRUCTION, "Back to Search", "< Prev"]
    assert len(desc) == 5
    assert desc[4].startswith("Makeover and refresh your rooms with just a single touch!")
    assert desc[4].endswith("This is ONLY the pillow cover, sold without the insert.")
    assert env.actions() == ["click[back to search]", "click[< prev]"]
    env.step("click[< prev]")
    features = env.step("click[features]").observation.split(SEP)
    assert features[4:6] == ["Imported", "16 Inches x 16 Inches - Double sided print - With "
                             "Zipper. Cut and sewn by hand. Insert not included."]


def test_done_page(env: WebShopEnv) -> None:
    env.step(QUERY)
    env.step("click[b0743jkhbv]")
    env.step('click[28" x 28"]')
    done = env.step("click[buy now]").observation
    assert done == SEP.join([
        "Thank you for shopping with us!", "Your code:", "None",
        "(Paste it in your MTurk interface.)", "Purchased", "asin", "B0743JKHBV", "options",
        '{"size": "28\\" x 28\\""}', "attrs", "None", "category", "None", "query", "None",
        "product category", "None", "Target", "asin", "options", "attrs", "price upper",
        "instuction text", "category", "product category", "query", "Goal", "None", "Reward",
        "Your score (min 0.0, max 1.0)", "1.0", "Reward Details", "None"])


# -- BeautifulSoup's whitespace rules and Jinja's printing, on a made-up product -------------

FAKE = {
    "asin": "B000000001", "Title": "T & <b>", "Price": "$1.0", "Rating": 4.5,
    "Description": " ", "BulletPoints": ["a", "", "\n", " b "], "Attributes": ["x"],
    "Reviews": [{"title": "t", "score": 5, "body": "ok"}, {"score": 3.0, "body": ""}],
    "options": {"color": ["red", "blue"], "pattern": ["red"]}, "category": "c", "query": "q",
    "product_category": "p",
}
VIEW = View("do it", {"B000000001": FAKE})


def test_empty_and_whitespace_values() -> None:
    base = ["Instruction:", "do it", "Back to Search", "< Prev"]
    sub = PageState(kind=SUB, keywords=("x",), page=1, asin="B000000001", sub_page="Features")
    # '' -> " " (no newline) -> an empty segment; "\n" is skipped; text is stripped
    assert render(sub, VIEW) == SEP.join([*base, "a", "", "b"])
    desc = PageState(kind=SUB, keywords=("x",), page=1, asin="B000000001",
                     sub_page="Description")
    assert render(desc, VIEW) == SEP.join([*base, ""])
    reviews = PageState(kind=SUB, keywords=("x",), page=1, asin="B000000001", sub_page="Reviews")
    # a missing title prints '' inside the template's quotes; numbers print as Python does
    assert render(reviews, VIEW) == SEP.join([*base, '"t"', "5", "ok", '""', "3.0"])


def test_item_page_values_and_duplicate_option_texts() -> None:
    item = PageState(kind=ITEM, keywords=("x",), page=1, asin="B000000001")
    assert render(item, VIEW) == SEP.join(
        ["Instruction:", "do it", "Back to Search", "< Prev", "color", "red", "blue", "pattern",
         "red", "T & <b>", "Price: $1.0", "Rating: 4.5", "Description", "Features", "Reviews",
         "Buy Now"])
    table = clickables(item, VIEW)
    # a repeated text keeps its first place and points at the last element (WebShop's dict)
    assert list(table) == ["back to search", "< prev", "description", "features", "reviews",
                           "buy now", "red", "blue"]
    assert table["red"].target == "pattern"
    assert "attributes" in clickables(item, View("do it", VIEW.products, show_attrs=True))


def test_results_page_beyond_the_results_and_page_names() -> None:
    state = PageState(kind=RESULTS, keywords=("a", "b"), page=2, results=("B000000001",))
    assert render(state, VIEW) == SEP.join(
        ["Instruction:", "do it", "Back to Search", "Page 2 (Total results: 1)", "< Prev",
         "Next >"])
    assert url(state, VIEW) == "http://127.0.0.1:3000/search_results/0/a+b/2"
    assert page_name(url(state, VIEW)) == "search_results"
    sub = PageState(kind=SUB, keywords=("item_page",), page=1, asin="B000000001",
                    sub_page="Reviews", options=(("color", "red"),))
    assert url(sub, VIEW).endswith("/item_sub_page/0/B000000001/item_page/1/Reviews/"
                                   "{'color': 'red'}")
    # WebShop reads the page name off the whole URL: keywords can mislead it, as there
    assert page_name(url(sub, VIEW)) == "item_page"
    done = PageState(kind=DONE, asin="B000000001", options=(("b", "<x>"), ("a", "'")),
                     reward=0.5)
    assert render(done, VIEW).split(SEP)[8] == '{"a": "\\u0027", "b": "\\u003cx\\u003e"}'
